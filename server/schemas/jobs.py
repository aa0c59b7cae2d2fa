"""Job bodies (``/api/jobs/{id}``): the status and progress of long work such as pre-labels."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict


class JobPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    kind: str
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    error: str | None
