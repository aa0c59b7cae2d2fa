"""Dataset import bodies (``/api/projects/{id}/imports``, ``/api/imports/{id}``)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel

from server.schemas.exports import DatasetFormat


class ImportPublic(BaseModel):
    id: int
    project_id: int
    format: DatasetFormat
    filename: str
    track_state: Literal["draft", "accepted"]
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    error: str | None
    summary: dict[str, Any] | None
    created_at: datetime
