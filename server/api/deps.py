"""Typed dependencies, so a handler's signature reads as its requirements.

``CurrentUser`` authenticates the bearer token; ``require(role)`` adds a check of the
account's own role (for what belongs to no project: creating projects, managing users).
``member(resource, role)`` is the check of every project-scoped route: the caller must be a
member, with ``role``, of the project that owns the resource its path names (for example
``member("video_id")`` on ``/videos/{video_id}/...``); the handler gets a ``Member``.
``Db`` is the database; handlers open short sessions on it (see the note at ``Db``).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

from fastapi import Depends, Request

from server.auth import Passwords, has_role
from server.config import Settings
from server.db.engine import Database
from server.db.models import User
from server.errors import Forbidden, Unauthorized
from server.ids import Id
from server.media import MediaStore
from server.services import members
from server.services.members import Member
from server.services.users import user_for_token

if TYPE_CHECKING:
    from server.jobs.worker import Workers


@dataclass
class AppState:
    settings: Settings
    db: Database
    media: MediaStore
    passwords: Passwords
    workers: Workers  # wake() it after committing a job, so it is sent at once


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


Lead = require("lead")


def member(resource: str, role: str = "annotator"):  # noqa: ANN201 - a dependency factory
    """``Annotated[Member, ...]``: the caller as a member of the project of the path's
    ``resource`` parameter (one of ``members.RESOURCES``), with at least ``role`` there."""
    if resource not in members.RESOURCES:
        raise ValueError(f"no project lookup for path parameter {resource!r}")

    def check(user: CurrentUser, state: State, **path: int) -> Member:
        with state.db.read() as session:
            project_id = members.project_of(session, resource=resource, value=path[resource])
            return members.member(session, user=user, project_id=project_id, role=role)

    parameters = [
        inspect.Parameter(resource, inspect.Parameter.KEYWORD_ONLY, annotation=Id),
        inspect.Parameter("user", inspect.Parameter.KEYWORD_ONLY, annotation=CurrentUser),
        inspect.Parameter("state", inspect.Parameter.KEYWORD_ONLY, annotation=State),
    ]
    check.__signature__ = inspect.Signature(parameters)  # type: ignore[attr-defined]
    return Annotated[Member, Depends(check)]


# The member checks the routes use, by the resource in their path.
InProject, LeadOfProject = member("project_id"), member("project_id", "lead")
OnVideo, LeadOnVideo = member("video_id"), member("video_id", "lead")
OnTrack, ReviewerOnTrack = member("track_id"), member("track_id", "reviewer")
OnObject, OnSuggestion, OnJob = member("object_id"), member("suggestion_id"), member("job_id")
OnTask, LeadOnTask = member("task_id"), member("task_id", "lead")
LeadOnExport, LeadOnImport = member("export_id", "lead"), member("import_id", "lead")
