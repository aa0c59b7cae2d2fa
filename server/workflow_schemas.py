"""Request and response bodies of the workflow API: tasks, review rounds, comments."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id
from server.schemas import InterpolationName, TrackPublic
from server.services.tasks import TaskView

TaskKind = Literal["objects", "points", "review", "double"]


class TaskPublic(BaseModel):
    id: int
    kind: TaskKind
    project_id: int
    video_id: int
    object_id: int | None
    track_id: int | None
    round: int | None = Field(description="the review round's number (review tasks)")
    state: Literal["open", "claimed", "waiting", "done"] = Field(
        description="open also after an expired lease; waiting: nobody may take it (see reason)"
    )
    reason: str | None
    assignee_id: int | None
    assignee: str | None
    excluded: list[int] = Field(description="users who may not take this review")
    lease_expires_at: datetime | None
    claimed_at: datetime | None
    completed_at: datetime | None
    created_at: datetime

    @classmethod
    def of(cls, view: TaskView) -> TaskPublic:
        t = view.task
        return cls(
            id=t.id,
            kind=t.kind,
            project_id=t.project_id,
            video_id=t.video_id,  # type: ignore[arg-type]
            object_id=t.object_id,
            track_id=t.track_id,
            round=view.round_number,
            state=view.state,
            reason=view.reason,  # type: ignore[arg-type]
            assignee_id=t.assignee_id if view.assignee else None,
            assignee=view.assignee,
            excluded=view.excluded,
            lease_expires_at=t.lease_expires_at,
            claimed_at=t.claimed_at,
            completed_at=t.completed_at,
            created_at=t.created_at,
        )


class TaskAssign(BaseModel):
    model_config = ConfigDict(extra="forbid")
    user_id: Id | None = Field(description="the new holder; null puts the task back in the queue")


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
