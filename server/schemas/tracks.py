"""Track bodies (``/api/videos/{id}/tracks``, ``/api/tracks/{id}``): keyframes in, the
dense track out, its revisions, interpolation previews and click hints.

Keyframe lists are checked by ``assist.keyframes.parse_keyframes`` in the services (they need
the video's extent); here they are only required to be lists of objects.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id

InterpolationName = Literal["assist", "paper", "linear"]
# What a stored track may show: also "imported" (a TAP-Vid import; its keyframes are its dense
# track, never re-interpolated by the assist).
TrackInterpolation = Literal["assist", "paper", "linear", "imported"]


class TrackCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    keyframes: list[dict[str, Any]] = Field(max_length=100000)
    tag: str = Field(default="", max_length=200)
    object_id: Id | None = None
    interpolation: InterpolationName = "assist"


class TrackUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    base_revision: int
    keyframes: list[dict[str, Any]] = Field(max_length=100000)
    tag: str | None = Field(default=None, max_length=200)
    interpolation: InterpolationName | None = None


class TrackPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    video_id: int
    object_id: int | None
    revision: int
    tag: str
    interpolation: TrackInterpolation
    state: Literal["draft", "in_review", "accepted"]
    keyframes: list[dict[str, Any]]
    points: list[list[float] | None]
    occluded: list[bool]
    method: str
    note: str | None
    provenance: dict[str, Any] | None = None
    score: float | None = Field(
        default=None,
        description="Review score of this revision (GET /api/tracks/{id}/score); null until then",
    )
    created_by: int | None
    updated_by: int | None
    created_at: datetime
    updated_at: datetime
    deleted_at: datetime | None = Field(
        default=None, description="set while deleted (POST /api/tracks/{id}/restore)"
    )
    deleted_by: int | None = None


class TrackRevisionPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    revision: int
    keyframes: list[dict[str, Any]]
    tag: str
    interpolation: TrackInterpolation
    author_id: int | None
    created_at: datetime


class InterpolateIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    keyframes: list[dict[str, Any]] = Field(max_length=100000)
    interpolation: InterpolationName = "assist"


class InterpolateOut(BaseModel):
    points: list[list[float] | None]
    occluded: list[bool]
    method: str
    note: str | None


class HintsOut(BaseModel):
    """Where to click next on a track (``assist.hints``): how much the flow doubts each
    frame, the frame of most doubt, and the frames where an EXIT is proposed."""

    doubt: list[float | None] = Field(
        description="per frame, px of forward-backward flow error summed from the nearer "
        "keyframe; null where occluded"
    )
    next_click: int | None = Field(description="the frame to check and click next, if any")
    exits: list[int] = Field(description="frames where the point probably goes out of view")
    note: str | None = Field(description="why there are no hints (no flow yet), else null")
