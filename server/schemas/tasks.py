"""Task bodies (``/api/tasks``): the queues of objects, points, review and double tasks."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from server.ids import Id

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


class TaskAssign(BaseModel):
    model_config = ConfigDict(extra="forbid")
    user_id: Id | None = Field(description="the new holder; null puts the task back in the queue")
