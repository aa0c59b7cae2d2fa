"""Project bodies (``/api/projects``): the workflow settings a lead creates and changes."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from server.schemas.users import Role

# How claim_next orders a project's review tasks: by submit time, or most suspicious first by
# the review score of the submitted revision (unscored ones after the scored, by submit time).
ReviewOrder = Literal["submitted", "model_score"]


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
