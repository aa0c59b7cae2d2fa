"""Review bodies (``/api/tracks/{id}/review``, ``/rounds``): a verdict in, the track and
the round now open out, and the refinement rounds of a track."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.schemas.tracks import InterpolationName, TrackPublic


class ReviewIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    verdict: Literal["agree", "correct"]
    base_revision: int
    keyframes: list[dict[str, Any]] | None = Field(default=None, max_length=100000)
    interpolation: InterpolationName | None = None
    comment: str | None = Field(default=None, max_length=10000)


class ReviewOut(BaseModel):
    track: TrackPublic
    next_round: int | None = Field(description="the round now open, or null when accepted")


class RoundPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    number: int
    start_revision: int
    submitted_revision: int
    submitted_by: int | None
    submitted_at: datetime
    editors: list[int]
    excluded: list[int]
    reviewer_id: int | None
    verdict: Literal["agree", "correct"] | None
    result_revision: int | None
    comment: str | None
    reviewed_at: datetime | None
    diff: dict[str, Any]
