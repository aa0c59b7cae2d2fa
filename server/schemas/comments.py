"""Comment bodies (``/api/tracks/{id}/comments``): a note on one frame of a track."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field


class CommentIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    t: int = Field(ge=0)
    text: str = Field(min_length=1, max_length=2000)


class CommentPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    track_id: int
    t: int
    text: str
    author_id: int | None
    created_at: datetime
