"""Request and response bodies of the API, separate per direction so nothing leaks.

Keyframe lists are checked by ``assist.keyframes.parse_keyframes`` in the services (they need
the video's extent); here they are only required to be lists of objects.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id

Role = Literal["annotator", "reviewer", "lead"]
InterpolationName = Literal["assist", "paper", "linear"]
# What a stored track may show: also "imported" (a TAP-Vid import; its keyframes are its dense
# track, never re-interpolated by the assist).
TrackInterpolation = Literal["assist", "paper", "linear", "imported"]
# How claim_next orders a project's review tasks: by submit time, or most suspicious first by
# the TAP-Net score of the submitted revision (unscored ones after the scored, by submit time).
ReviewOrder = Literal["submitted", "model_score"]


class LoginIn(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


class UserPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    username: str
    role: Role


class UserAccount(UserPublic):
    """A user as leads administer them (``/api/users``)."""

    active: bool


class LoginOut(BaseModel):
    token: str
    expires_at: datetime
    user: UserPublic


class UserCreate(BaseModel):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=1024)
    role: Role


class UserUpdate(BaseModel):
    """What a lead may change of a user; fields left out stay as they are."""

    model_config = ConfigDict(extra="forbid")
    role: Role | None = None
    active: bool | None = Field(default=None, description="false: sign in no more")
    password: str | None = Field(default=None, min_length=8, max_length=1024)


class ProjectCreate(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    description: str = Field(default="", max_length=10000)
    max_objects: int = Field(default=10, ge=1, le=100)
    points_per_object: int = Field(default=3, ge=1, le=100)
    box_interval: int = Field(default=30, ge=1, le=10000)
    min_review_rounds: int = Field(default=1, ge=1, le=100)
    lease_minutes: int = Field(default=30, ge=1, le=10080)
    idle_seconds: int = Field(default=120, ge=1, le=86400)
    review_order: ReviewOrder = "submitted"


class ProjectUpdate(BaseModel):
    """Workflow settings a lead may change; fields left out stay as they are."""

    model_config = ConfigDict(extra="forbid")
    name: str | None = Field(default=None, min_length=1, max_length=200)
    description: str | None = Field(default=None, max_length=10000)
    max_objects: int | None = Field(default=None, ge=1, le=100)
    points_per_object: int | None = Field(default=None, ge=1, le=100)
    box_interval: int | None = Field(default=None, ge=1, le=10000)
    min_review_rounds: int | None = Field(default=None, ge=1, le=100)
    lease_minutes: int | None = Field(default=None, ge=1, le=10080)
    idle_seconds: int | None = Field(default=None, ge=1, le=86400)
    review_order: ReviewOrder | None = None


class ProjectPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    description: str
    max_objects: int
    points_per_object: int
    box_interval: int
    min_review_rounds: int
    lease_minutes: int
    idle_seconds: int
    review_order: ReviewOrder
    created_at: datetime
    role: Role | None = Field(default=None, description="your role in the project")


class MemberCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=1, max_length=64)
    role: Role


class MemberUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    role: Role


class MemberPublic(BaseModel):
    user_id: int
    username: str
    role: Role
    active: bool
    added_at: datetime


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
    provenance: dict[str, Any] | None = None
    created_at: datetime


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
        description="TAP-Net score of this revision (GET /api/tracks/{id}/score); null until then",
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


Box = tuple[float, float, float, float]


class ObjectCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: str = Field(min_length=1, max_length=200)
    boxes: dict[int, Box] = Field(default_factory=dict)


class ObjectUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    base_revision: int
    label: str | None = Field(default=None, min_length=1, max_length=200)
    boxes: dict[int, Box] | None = None


class ObjectPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    video_id: int
    label: str
    boxes: dict[int, Box]
    revision: int
    created_by: int | None
    updated_at: datetime
    deleted_at: datetime | None = Field(
        default=None, description="set while deleted (POST /api/objects/{id}/restore)"
    )
    deleted_by: int | None = None


class JobPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    kind: str
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    error: str | None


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


class Distribution(BaseModel):
    count: int
    mean: float | None
    median: float | None
    min: float | None
    max: float | None


class VideoStatsPublic(BaseModel):
    video_id: int
    name: str
    points: int
    clusters: int
    track_ids: list[int]
    diameter: list[float | None]
    segments: list[int]
    occluded_fraction: list[float]
    cluster: list[int]


class ProjectStatsPublic(BaseModel):
    project_id: int
    tracks: TrackSelection
    note: str | None
    videos: int
    points: int
    points_per_video: Distribution
    diameter: Distribution
    segments: Distribution
    occluded_fraction: Distribution
    clusters_per_video: Distribution
    skipped: list[dict[str, Any]]
    per_video: list[VideoStatsPublic]
