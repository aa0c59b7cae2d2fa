"""User bodies (``/api/users``, ``/api/me``) and ``Role``, the role a user holds and a
member holds in a project."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Role = Literal["annotator", "reviewer", "lead"]


class UserPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    username: str
    role: Role


class UserAccount(UserPublic):
    """A user as leads administer them (``/api/users``)."""

    active: bool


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
