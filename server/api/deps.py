"""Typed dependencies, so a handler's signature reads as its requirements.

``CurrentUser`` authenticates the bearer token; ``require(role)`` adds a check of the
account's own role (for what belongs to no project: creating projects, managing users).
``member(resource, role)`` is the check of every project-scoped route: the caller must be a
member, with ``role``, of the project that owns the resource its path names (for example
``member("video_id")`` on ``/videos/{video_id}/...``); the handler gets a ``Member``.
``Db`` is the database; handlers open short sessions on it (see the note at ``Db``).

Blind double annotation (``services.visibility``) is checked here too, so a route cannot
forget it: a route on a track takes ``VisibleTrack`` or ``EditableTrack`` (the member check
and the track visible, or editable, to the caller), one that creates tracks on a video
``CreatorOnVideo``, one that lists a video's tracks ``VisibleVideo`` (the ``Viewer`` knows
which to leave out), and exports and statistics ``LeadSeesProject``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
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
from server.services import members, visibility
from server.services.members import Member
from server.services.prelabels import get_suggestion
from server.services.users import user_for_token

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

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


def _dependency(resource: str, check: Callable[..., Member]) -> Callable[..., Member]:
    """``check`` with the signature FastAPI resolves: the path's ``resource``, the caller and
    the state."""
    parameters = [
        inspect.Parameter(resource, inspect.Parameter.KEYWORD_ONLY, annotation=Id),
        inspect.Parameter("user", inspect.Parameter.KEYWORD_ONLY, annotation=CurrentUser),
        inspect.Parameter("state", inspect.Parameter.KEYWORD_ONLY, annotation=State),
    ]
    check.__signature__ = inspect.Signature(parameters)  # type: ignore[attr-defined]
    return check


def _member(session: Session, resource: str, value: int, user: User, role: str) -> Member:
    project_id = members.project_of(session, resource=resource, value=value)
    return members.member(session, user=user, project_id=project_id, role=role)


def member(resource: str, role: str = "annotator"):  # noqa: ANN201 - a dependency factory
    """``Annotated[Member, ...]``: the caller as a member of the project of the path's
    ``resource`` parameter (one of ``members.RESOURCES``), with at least ``role`` there."""
    if resource not in members.RESOURCES:
        raise ValueError(f"no project lookup for path parameter {resource!r}")

    def check(user: CurrentUser, state: State, **path: int) -> Member:
        with state.db.read() as session:
            return _member(session, resource, path[resource], user, role)

    return Annotated[Member, Depends(_dependency(resource, check))]


# The dependencies that apply the blind-annotation policy, by what they check ("track",
# "video", "project"): tests/server/api/test_visibility.py walks the routes for them.
VISIBILITY: dict[Callable[..., Member], str] = {}


def visible_track(role: str = "annotator", *, editing: bool = False):  # noqa: ANN201
    """``member("track_id", role)``, and the track visible to the caller (403), with
    ``editing`` also one they may change (409): ``visibility.check_visible``. One session."""

    def check(user: CurrentUser, state: State, track_id: int) -> Member:
        with state.db.read() as session:
            caller = _member(session, "track_id", track_id, user, role)
            visibility.check_visible(session, user=caller, track_id=track_id, editing=editing)
            return caller

    VISIBILITY[_dependency("track_id", check)] = "track"  # (_dependency returns check)
    return Annotated[Member, Depends(check)]


def creator(resource: str):  # noqa: ANN201 - a dependency factory
    """``member(resource)``, and the caller may create tracks on the video (of the
    suggestion) the path names: 409 while they annotate it blind
    (``visibility.check_may_create``)."""

    def check(user: CurrentUser, state: State, **path: int) -> Member:
        with state.db.read() as session:
            caller = _member(session, resource, path[resource], user, "annotator")
            video_id = path[resource]
            if resource == "suggestion_id":
                video_id = get_suggestion(session, suggestion_id=video_id).video_id
            visibility.check_may_create(session, user=caller, video_id=video_id)
            return caller

    VISIBILITY[_dependency(resource, check)] = "video"
    return Annotated[Member, Depends(check)]


@dataclass(frozen=True)
class Viewer(Member):
    """A member looking at one video: ``hidden`` are the ids of its tracks they may not see
    (``visibility.hidden_tracks``), to leave out of what they are shown."""

    hidden: frozenset[int] = frozenset()


def _viewer(user: CurrentUser, state: State, video_id: int) -> Viewer:
    with state.db.read() as session:
        caller = _member(session, "video_id", video_id, user, "annotator")
        hidden = visibility.hidden_tracks(session, user=caller, video_id=video_id)
        return Viewer(caller.id, caller.username, caller.role, caller.project_id, frozenset(hidden))


VISIBILITY[_dependency("video_id", _viewer)] = "video"


def seeing(resource: str, role: str = "lead"):  # noqa: ANN201 - a dependency factory
    """``member(resource, role)``, and the caller sees the whole project (exports and
    statistics): 409 while they annotate one of its videos blind
    (``visibility.check_sees_project``)."""

    def check(user: CurrentUser, state: State, **path: int) -> Member:
        with state.db.read() as session:
            caller = _member(session, resource, path[resource], user, role)
            visibility.check_sees_project(session, user=caller, project_id=caller.project_id)
            return caller

    VISIBILITY[_dependency(resource, check)] = "project"
    return Annotated[Member, Depends(check)]


# The member checks the routes use, by the resource in their path.
InProject, LeadOfProject = member("project_id"), member("project_id", "lead")
OnVideo, LeadOnVideo = member("video_id"), member("video_id", "lead")
VisibleTrack, EditableTrack = visible_track(), visible_track(editing=True)
ReviewerOnVisibleTrack = visible_track("reviewer")
CreatorOnVideo, CreatorOnSuggestion = creator("video_id"), creator("suggestion_id")
VisibleVideo = Annotated[Viewer, Depends(_viewer)]
LeadSeesProject, LeadSeesExport = seeing("project_id"), seeing("export_id")
OnObject, OnSuggestion, OnJob = member("object_id"), member("suggestion_id"), member("job_id")
OnTask, LeadOnTask = member("task_id"), member("task_id", "lead")
LeadOnExport, LeadOnImport = member("export_id", "lead"), member("import_id", "lead")
