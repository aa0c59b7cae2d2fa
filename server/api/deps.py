"""Typed dependencies, so a handler's signature reads as its requirements.

``CurrentUser`` authenticates the bearer token; ``require(role)`` adds the role check.
``Db`` is the database; handlers open short sessions on it (see the note at ``Db``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from server.auth import Passwords, has_role
from server.config import Settings
from server.db.engine import Database
from server.db.models import User
from server.errors import Forbidden, Unauthorized
from server.jobs.worker import InProcessWorkers
from server.media import MediaStore
from server.services.users import user_for_token


@dataclass
class AppState:
    settings: Settings
    db: Database
    media: MediaStore
    passwords: Passwords
    workers: InProcessWorkers | None


def get_state(request: Request) -> AppState:
    return request.app.state.tapvid


State = Annotated[AppState, Depends(get_state)]


def get_db(state: State) -> Database:
    return state.db


# Handlers open sessions themselves (``with db.read() as session``) for as short a time as
# they need them. Generator dependencies would hold a connection until the response has been
# sent; under load, requests holding a reader while waiting for the single SQLite writer then
# starve the pool (measured with benchmarks/api_load.py).
Db = Annotated[Database, Depends(get_db)]


def bearer_token(request: Request) -> str:
    header = request.headers.get("Authorization", "")
    scheme, _, token = header.partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        raise Unauthorized(
            "authentication required: send 'Authorization: Bearer <token>' (POST /api/auth/login)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return token.strip()


Token = Annotated[str, Depends(bearer_token)]


def current_user(token: Token, state: State) -> User:
    with state.db.read() as session:
        return user_for_token(session, token=token)


CurrentUser = Annotated[User, Depends(current_user)]


def check_role(user: User, role: str) -> None:
    if not has_role(user.role, role):
        raise Forbidden(f"this needs the {role} role; you are {user.role}")


def require(role: str):  # noqa: ANN201 - a dependency factory
    def check(user: CurrentUser) -> User:
        check_role(user, role)
        return user

    return Annotated[User, Depends(check)]


Reviewer = require("reviewer")
Lead = require("lead")
