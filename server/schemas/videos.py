"""Video bodies (``/api/videos``): ingest and flow status, frame size and rate."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class VideoPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    project_id: int
    name: str
    status: Literal["queued", "processing", "ready", "failed"]
    progress: float
    error: str | None
    warning: str | None = Field(
        default=None, description="a ready video whose file gave fewer frames than it states"
    )
    n_frames: int | None
    width: int | None
    height: int | None
    fps: float | None
    stated_fps: float | None = Field(
        default=None,
        description="the frame rate the file states, where its timestamps disagree (fps is "
        "then the timestamps' average)",
    )
    source_width: int | None
    source_height: int | None
    flow_status: Literal["pending", "running", "ready", "failed"]
    flow_progress: float
    flow_error: str | None
    flow_engine: str | None = Field(
        default=None,
        description="the engine, with its preset, that computed the stored flow "
        "(TAPVID_FLOW_ENGINE when it was computed: dis-medium, deepflow ...)",
    )
    provenance: dict[str, Any] | None = None
    created_at: datetime
