"""Dataset export bodies (``/api/projects/{id}/exports``, ``/api/exports/{id}``), and the
dataset formats and track selections that imports and statistics share with them."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id

DatasetFormat = Literal["tapvid-davis", "tapvid-kinetics", "tapvid-rgb-stacking"]
TrackSelection = Literal["accepted", "all"]


class ExportCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    format: DatasetFormat
    resolution: Literal[256, "native"] = 256
    tracks: TrackSelection = "accepted"
    videos: list[Id] | None = Field(default=None, min_length=1, max_length=100000)
    shards: int = Field(default=10, ge=1, le=9999, description="tapvid-kinetics shard count")


class ExportPublic(BaseModel):
    id: int
    project_id: int
    format: DatasetFormat
    resolution: Literal[256, "native"]
    tracks: TrackSelection
    videos: list[int] | None
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    error: str | None
    summary: dict[str, Any] | None
    download: str | None
    filename: str
    created_at: datetime
    removed_at: datetime | None = Field(
        description="when retention deleted the file (download is then null)"
    )


class DownloadLink(BaseModel):
    url: str = Field(description="GET it without an Authorization header, until expires_at")
    expires_at: datetime
