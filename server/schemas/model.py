"""Model bodies (the ``model`` router): pre-label and accept jobs, suggestions, track scores."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id
from server.schemas.jobs import JobPublic
from server.schemas.tracks import InterpolationName


class QueryPoint(BaseModel):
    """A point to track: frame ``t`` and image pixels ``(x, y)``; ``object_id`` files the
    suggestion (and the track made from it) under a stage-1 object of the video."""

    model_config = ConfigDict(extra="forbid")
    t: int
    x: float
    y: float
    object_id: Id | None = None


class PrelabelIn(BaseModel):
    """Either ``points`` (for example the ENTER clicks of an annotator) or
    ``points_per_object``: that many points sampled inside each object's stage-1 boxes (all
    objects of the video, or ``object_ids``). With neither, the project's M points per object
    are sampled."""

    model_config = ConfigDict(extra="forbid")
    points: list[QueryPoint] | None = Field(default=None, min_length=1, max_length=500)
    points_per_object: int | None = Field(default=None, ge=1, le=100)
    object_ids: list[Id] | None = Field(default=None, min_length=1, max_length=100)
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="of the point sampling")


class PrelabelOut(BaseModel):
    job: JobPublic
    queries: list[QueryPoint] = Field(description="the points the job tracks, in order")


class SuggestionPublic(BaseModel):
    """A machine-made track; never a human one until accepted (``track_id``)."""

    model_config = ConfigDict(from_attributes=True)
    id: int
    video_id: int
    object_id: int | None
    job_id: int | None
    query: dict[str, Any]
    points: list[list[float] | None]
    occluded: list[bool]
    confidence: list[float]
    model: str
    checkpoint_sha256: str | None
    status: Literal["open", "accepted"]
    track_id: int | None
    accepted_by: int | None
    accepted_at: datetime | None
    created_by: int | None
    created_at: datetime


class AcceptIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    tag: str = Field(default="", max_length=200)
    object_id: Id | None = Field(default=None, description="default: the suggestion's object")
    interpolation: InterpolationName = "assist"


class AcceptOut(BaseModel):
    job: JobPublic = Field(description="the accept job; poll GET /api/jobs/{id}")
    suggestion: SuggestionPublic = Field(description="names the track once the job is done")


class TrackScorePublic(BaseModel):
    """What the video's flow and frames say against one submitted revision of a track
    (``services.scores``).

    ``score`` is in [0, 1], higher is more suspicious: the mean suspicion of the track's
    three worst frames, a frame fully suspicious 8 px (at 256x256) off where the flow from
    the track's other frames puts the point, or marked hidden where the flow carries the
    point on, looking the same, for 3 frames. ``suspicious_frames`` are the frames worth a
    look, one per problem, most suspicious first; ``per_frame_distance`` is in image
    pixels, ``None`` where the point is marked hidden or the flow reaches no frame there.
    ``model`` names the evidence (``evidence:flow``); ``checkpoint_sha256`` is ``None``.
    """

    model_config = ConfigDict(from_attributes=True)
    track_id: int
    revision: int
    score: float
    suspicious_frames: list[int]
    per_frame_distance: list[float | None]
    model: str
    checkpoint_sha256: str | None
