"""Member bodies (``/api/projects/{id}/members``): who is in a project, in which role."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from server.schemas.users import Role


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
