"""Sign-in bodies (``/api/auth/login``): credentials in, the bearer token and its user out."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from server.schemas.users import UserPublic


class LoginIn(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


class LoginOut(BaseModel):
    token: str
    expires_at: datetime
    user: UserPublic
