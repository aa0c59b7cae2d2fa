"""Tables. Track revisions are append-only: every save of a track adds one and keeps the rest.

Coordinates stored here follow DESIGN.md (image pixels, origin at the outer top-left corner).
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    String,
    Text,
    UniqueConstraint,
    event,
    select,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, column_property, mapped_column, relationship
from sqlalchemy.types import TypeDecorator

ROLES = ("annotator", "reviewer", "lead")
VIDEO_STATUSES = ("queued", "processing", "ready", "failed")
FLOW_STATUSES = ("pending", "running", "ready", "failed")
JOB_STATUSES = ("queued", "running", "done", "failed")
TRACK_STATES = ("draft", "in_review", "accepted")
TASK_KINDS = ("objects", "points", "review", "double")
TASK_STATUSES = ("open", "claimed", "done")


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend (SQLite drops the zone otherwise)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        return value.astimezone(UTC) if value is not None else None

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON, datetime: UTCDateTime}


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ApiToken(Base):
    """A login token, or a short-lived key for one thing (``scope``, e.g. ``export:12``: a
    download link); only its SHA-256 is stored. A scoped key is never a bearer token."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column()
    revoked: Mapped[bool] = mapped_column(Boolean, default=False)
    scope: Mapped[str | None] = mapped_column(String(64), default=None)


class LoginFailure(Base):
    """Consecutive failed logins per user name (known or not), for slowing down guessing."""

    __tablename__ = "login_failures"

    username: Mapped[str] = mapped_column(String(64), primary_key=True)
    failures: Mapped[int] = mapped_column(Integer, default=0)
    last_failure_at: Mapped[datetime] = mapped_column(default=utcnow)


class Project(Base):
    __tablename__ = "projects"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    max_objects: Mapped[int] = mapped_column(Integer, default=10)
    points_per_object: Mapped[int] = mapped_column(Integer, default=3)
    box_interval: Mapped[int] = mapped_column(Integer, default=30)
    min_review_rounds: Mapped[int] = mapped_column(Integer, default=1, server_default="1")
    lease_minutes: Mapped[int] = mapped_column(Integer, default=30, server_default="30")
    idle_seconds: Mapped[int] = mapped_column(Integer, default=120, server_default="120")
    # "submitted": reviews in submit order; "model_score": most suspicious (TrackScore) first.
    review_order: Mapped[str] = mapped_column(
        String(16), default="submitted", server_default="submitted"
    )
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ProjectMember(Base):
    """A user's role in one project. Every project-scoped operation needs one (the lead who
    creates a project becomes its first); the account's own ``User.role`` is for the
    operations of no project (creating projects, managing users)."""

    __tablename__ = "project_members"

    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    role: Mapped[str] = mapped_column(String(16))
    added_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    added_at: Mapped[datetime] = mapped_column(default=utcnow)
    user: Mapped[User] = relationship(foreign_keys=[user_id], lazy="selectin")


CANCELLED = "cancelled: a lead deleted the video while its frames were being decoded"
"""``Video.error`` of a video whose ingest a lead cancelled; its job deletes it on stopping."""
UNFINISHED_UPLOAD = (
    "the upload did not finish: the server stopped while storing the file; delete this and "
    "upload the file again"
)
"""``Video.error`` of a video whose file was never stored (``services.videos``)."""
UPLOAD_GRACE = timedelta(hours=1)
"""How long a video or import may wait for its file to be stored (uploaded to S3: minutes
for ``max_upload_mb``) before it is taken for an upload a stopped process left unfinished."""


class Video(Base):
    __tablename__ = "videos"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(255))
    source_kind: Mapped[str] = mapped_column(String(16))  # "video" | "images"
    status: Mapped[str] = mapped_column(String(16), default="queued")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    # A ready video whose file gave fewer frames than it states (truncated or damaged).
    warning: Mapped[str | None] = mapped_column(Text, default=None)
    n_frames: Mapped[int | None] = mapped_column(Integer, default=None)
    width: Mapped[int | None] = mapped_column(Integer, default=None)
    height: Mapped[int | None] = mapped_column(Integer, default=None)
    fps: Mapped[float | None] = mapped_column(Float, default=None)
    # The rate the file states, kept where its timestamps disagree (then fps is theirs).
    stated_fps: Mapped[float | None] = mapped_column(Float, default=None)
    source_width: Mapped[int | None] = mapped_column(Integer, default=None)
    source_height: Mapped[int | None] = mapped_column(Integer, default=None)
    flow_status: Mapped[str] = mapped_column(String(16), default="pending")
    flow_progress: Mapped[float] = mapped_column(Float, default=0.0)
    flow_error: Mapped[str | None] = mapped_column(Text, default=None)
    # What computed the stored flow, with its preset (``FlowEngine.resolved``): "dis-medium".
    flow_engine: Mapped[str | None] = mapped_column(String(32), default=None)
    frame_ext: Mapped[str] = mapped_column(String(8), default="jpg", server_default="jpg")
    provenance: Mapped[dict[str, Any] | None] = mapped_column(default=None)  # imported videos
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class VideoObject(Base):
    """Stage 1: a labelled object with a box every ``box_interval`` frames."""

    __tablename__ = "objects"

    id: Mapped[int] = mapped_column(primary_key=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    label: Mapped[str] = mapped_column(String(200))
    boxes: Mapped[dict[str, Any]] = mapped_column(default=dict)  # "t" -> [x0, y0, x1, y1]
    revision: Mapped[int] = mapped_column(Integer, default=1)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)
    # Deleted, and restorable: a deleted object is left out of every list, task, figure and
    # export (``services.objects``), and so are the tracks deleted with it at the same moment.
    deleted_at: Mapped[datetime | None] = mapped_column(default=None, index=True)
    deleted_by: Mapped[int | None] = mapped_column(default=None)  # a user id (migration 0011)


class Track(Base):
    """The current state of a point track; its history is in ``track_revisions``."""

    __tablename__ = "tracks"

    id: Mapped[int] = mapped_column(primary_key=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    object_id: Mapped[int | None] = mapped_column(ForeignKey("objects.id", ondelete="SET NULL"))
    revision: Mapped[int] = mapped_column(Integer, default=1)
    tag: Mapped[str] = mapped_column(String(200), default="")
    interpolation: Mapped[str] = mapped_column(String(16), default="assist")
    state: Mapped[str] = mapped_column(String(16), default="draft")
    keyframes: Mapped[list[Any]] = mapped_column(default=list)
    points: Mapped[list[Any]] = mapped_column(default=list)
    occluded: Mapped[list[Any]] = mapped_column(default=list)
    method: Mapped[str] = mapped_column(String(16), default="linear")
    note: Mapped[str | None] = mapped_column(Text, default=None)
    provenance: Mapped[dict[str, Any] | None] = mapped_column(default=None)  # imported tracks
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    updated_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)
    # Deleted, and restorable with every revision: left out of lists, tasks, figures and
    # exports (``services.tracks.delete_track``).
    deleted_at: Mapped[datetime | None] = mapped_column(default=None, index=True)
    deleted_by: Mapped[int | None] = mapped_column(default=None)  # a user id (migration 0011)


class TrackRevision(Base):
    """One saved state of a track, never changed once written."""

    __tablename__ = "track_revisions"
    __table_args__ = (UniqueConstraint("track_id", "revision"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    keyframes: Mapped[list[Any]] = mapped_column()
    tag: Mapped[str] = mapped_column(String(200), default="")
    interpolation: Mapped[str] = mapped_column(String(16))
    author_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Job(Base):
    """Long work (ingest, flow, export, ...) with persisted state, so progress and crashes
    show; also the outbox of the job engine (``server.jobs.outbox``): ``sent_at`` is when the
    row was handed to its queue (empty: not yet), ``heartbeat_at`` the last sign of life of
    the worker running it."""

    __tablename__ = "jobs"

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(String(32), index=True)
    payload: Mapped[dict[str, Any]] = mapped_column(default=dict)
    status: Mapped[str] = mapped_column(String(16), default="queued", index=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)
    sent_at: Mapped[datetime | None] = mapped_column(default=None)
    heartbeat_at: Mapped[datetime | None] = mapped_column(default=None)


class Export(Base):
    """A TAP-Vid export of a project; its state and progress are its job's."""

    __tablename__ = "exports"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    format: Mapped[str] = mapped_column(String(32))
    resolution: Mapped[str] = mapped_column(String(8))  # "256" | "native"
    tracks: Mapped[str] = mapped_column(String(16))  # "accepted" | "all"
    video_ids: Mapped[list[Any] | None] = mapped_column(default=None)  # None: every video
    shards: Mapped[int] = mapped_column(Integer, default=10)
    filename: Mapped[str] = mapped_column(String(255))
    summary: Mapped[dict[str, Any] | None] = mapped_column(default=None)  # set when written
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    removed_at: Mapped[datetime | None] = mapped_column(default=None)  # file deleted (retention)
    job: Mapped[Job | None] = relationship(lazy="joined")


class Import(Base):
    """A TAP-Vid dataset imported into a project; its state and progress are its job's."""

    __tablename__ = "imports"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    format: Mapped[str] = mapped_column(String(32))
    filename: Mapped[str] = mapped_column(String(255))
    track_state: Mapped[str] = mapped_column(String(16))  # the state imported tracks get
    summary: Mapped[dict[str, Any] | None] = mapped_column(default=None)  # set when stored
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    job: Mapped[Job | None] = relationship(lazy="joined")


class ReviewRound(Base):
    """One round of a track: the edits since the last round, submitted, then one verdict.

    ``diff`` compares ``submitted_revision`` with ``start_revision`` (keyframes moved, added
    and deleted; per-frame displacement of the dense track, kept in ``points``).
    """

    __tablename__ = "review_rounds"
    __table_args__ = (UniqueConstraint("track_id", "number"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    number: Mapped[int] = mapped_column(Integer)
    start_revision: Mapped[int] = mapped_column(Integer)  # 0: the round that created the track
    submitted_revision: Mapped[int] = mapped_column(Integer)
    submitted_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    submitted_at: Mapped[datetime] = mapped_column(default=utcnow)
    editors: Mapped[list[Any]] = mapped_column(default=list)  # user ids, in order of first edit
    excluded: Mapped[list[Any]] = mapped_column(default=list)  # who may not review this round
    points: Mapped[list[Any]] = mapped_column(default=list)  # dense track of submitted_revision
    diff: Mapped[dict[str, Any]] = mapped_column(default=dict)
    reviewer_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    verdict: Mapped[str | None] = mapped_column(String(16), default=None)  # agree | correct
    result_revision: Mapped[int | None] = mapped_column(Integer, default=None)
    comment: Mapped[str | None] = mapped_column(Text, default=None)
    reviewed_at: Mapped[datetime | None] = mapped_column(default=None)


class Task(Base):
    """A unit of queued work: a video's objects, an object's points, or a round's review.

    ``key`` makes creation idempotent (``objects:v7``, ``points:o3``, ``review:r12``). A claim
    holds the task until ``lease_expires_at``; after that the next claim may take it.
    """

    __tablename__ = "tasks"

    id: Mapped[int] = mapped_column(primary_key=True)
    key: Mapped[str] = mapped_column(String(64), unique=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    object_id: Mapped[int | None] = mapped_column(ForeignKey("objects.id", ondelete="CASCADE"))
    track_id: Mapped[int | None] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    round_id: Mapped[int | None] = mapped_column(ForeignKey("review_rounds.id", ondelete="CASCADE"))
    status: Mapped[str] = mapped_column(String(16), default="open", index=True)
    assignee_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    lease_expires_at: Mapped[datetime | None] = mapped_column(default=None)
    claimed_at: Mapped[datetime | None] = mapped_column(default=None)
    completed_at: Mapped[datetime | None] = mapped_column(default=None)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class TrackComment(Base):
    """A note pinned to one frame of a track (plain text, shown as text)."""

    __tablename__ = "track_comments"

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    t: Mapped[int] = mapped_column(Integer)
    text: Mapped[str] = mapped_column(Text)
    author_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Activity(Base):
    """A moment a user was working (claim, heartbeat, submit, review, ...), for accounting.

    Track edits count too; they are read from ``track_revisions`` rather than copied here.
    """

    __tablename__ = "activity"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"))
    task_id: Mapped[int | None] = mapped_column(ForeignKey("tasks.id", ondelete="SET NULL"))
    stage: Mapped[str] = mapped_column(String(16))  # objects | points | review
    action: Mapped[str] = mapped_column(String(16))
    at: Mapped[datetime] = mapped_column(default=utcnow)


class DoubleAnnotation(Base):
    """A video a lead marked for independent double annotation (issue 6, item 4).

    ``queries`` are the first round's query points, one per first-round track: its first
    ``ENTER`` keyframe (``{"track_id", "t", "x", "y"}``), fixed when the video is marked. The
    ``double`` task hands them to a second annotator, who never edited or reviewed those
    tracks and does not see them until the task is done.
    """

    __tablename__ = "double_annotations"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(
        ForeignKey("projects.id", ondelete="CASCADE"), index=True
    )
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), unique=True)
    task_id: Mapped[int | None] = mapped_column(ForeignKey("tasks.id", ondelete="SET NULL"))
    queries: Mapped[list[Any]] = mapped_column(default=list)
    second_annotator_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), default=None
    )
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class DoubleTrack(Base):
    """The second annotator's track of one query point, paired with the first-round track."""

    __tablename__ = "double_tracks"
    __table_args__ = (UniqueConstraint("double_id", "query_index"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    double_id: Mapped[int] = mapped_column(
        ForeignKey("double_annotations.id", ondelete="CASCADE"), index=True
    )
    query_index: Mapped[int] = mapped_column(Integer)
    first_track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    second_track_id: Mapped[int] = mapped_column(
        ForeignKey("tracks.id", ondelete="CASCADE"), unique=True
    )


class Suggestion(Base):
    """A machine-made track (a TAP-Net pre-label) of one query point, kept apart from the
    human tracks: it becomes a track only when someone accepts it (``track_id`` then).

    ``points`` per frame ``[x, y]`` or ``None`` where the model says occluded, ``confidence``
    per frame the predicted probability of being visible; ``model`` and
    ``checkpoint_sha256`` name the weights, ``created_by`` who asked for it.
    """

    __tablename__ = "suggestions"

    id: Mapped[int] = mapped_column(primary_key=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    object_id: Mapped[int | None] = mapped_column(ForeignKey("objects.id", ondelete="SET NULL"))
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    query: Mapped[dict[str, Any]] = mapped_column()  # {"t", "x", "y"} in image pixels
    points: Mapped[list[Any]] = mapped_column()
    occluded: Mapped[list[Any]] = mapped_column()
    confidence: Mapped[list[Any]] = mapped_column()
    model: Mapped[str] = mapped_column(String(64))
    checkpoint_sha256: Mapped[str | None] = mapped_column(String(64))
    status: Mapped[str] = mapped_column(String(16), default="open")  # open | accepted
    track_id: Mapped[int | None] = mapped_column(ForeignKey("tracks.id", ondelete="SET NULL"))
    accepted_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    accepted_at: Mapped[datetime | None] = mapped_column(default=None)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class TrackScore(Base):
    """The model's opinion of one submitted revision of a track (``services.scores``)."""

    __tablename__ = "track_scores"
    __table_args__ = (UniqueConstraint("track_id", "revision"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[int] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    score: Mapped[float] = mapped_column(Float)  # 0: the model agrees everywhere, 1: nowhere
    suspicious_frames: Mapped[list[Any]] = mapped_column()  # most suspicious first
    per_frame_distance: Mapped[list[Any]] = mapped_column()  # px, None unless both visible
    occlusion_disagreement: Mapped[list[Any]] = mapped_column()  # frames
    model: Mapped[str] = mapped_column(String(64))
    checkpoint_sha256: Mapped[str | None] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


# The score of a track's current revision (None until scored), read with every track row so
# that a client asks GET /api/tracks/{id}/score only for tracks that have one. ``score`` is
# None where the row was not read (a new track) or the revision changed since.
Track._score = column_property(
    select(TrackScore.score)
    .where(TrackScore.track_id == Track.id, TrackScore.revision == Track.revision)
    .correlate_except(TrackScore)
    .scalar_subquery()
)
Track.score = property(lambda track: track.__dict__.get("_score"))


@event.listens_for(Track.revision, "set")
def _forget_score(target: Track, value: int, old: int, initiator: Any) -> None:
    target.__dict__.pop("_score", None)
