"""Project membership: who may work in a project, and in which role.

Every project-scoped operation (its videos, frames, objects, tracks, reviews, tasks,
exports, ...) needs the caller to be a member of that project, with a role there: a lead of
one project may be an annotator in another, or not a member at all. The account's own role
(``User.role``) only governs what belongs to no project: creating projects (the creator
becomes the project's first lead) and managing users.

:func:`member` is the one check; ``server.api.deps`` calls it for every route through the
resource in its path, and it returns a :class:`Member`, which the services take wherever
they need to know who acts and in which role.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.auth import has_role
from server.db.models import (
    Export,
    Import,
    Job,
    ProjectMember,
    Suggestion,
    Task,
    Track,
    User,
    Video,
    VideoObject,
    utcnow,
)
from server.errors import Conflict, Forbidden, NotFound, Unprocessable
from server.services.lookup import get_or_404
from server.services.projects import get_project
from server.services.tasks import release_held


@dataclass(frozen=True)
class Member:
    """A user acting in one project: ``role`` is their role there."""

    id: int
    username: str
    role: str
    project_id: int


def member(session: Session, *, user: User, project_id: int, role: str = "annotator") -> Member:
    """``user`` as a member of the project with at least ``role`` there; 404 for a project
    that does not exist, 403 for one they are not a member of or a role they lack."""
    get_project(session, project_id=project_id)
    found = session.get(ProjectMember, (project_id, user.id))
    if found is None:
        raise Forbidden(
            f"you are not a member of project {project_id}; a lead of the project can add you"
        )
    if not has_role(found.role, role):
        raise Forbidden(f"this needs the {role} role in project {project_id}; you are {found.role}")
    return Member(user.id, user.username, found.role, project_id)


def _scalar_or_404(session: Session, query: Any, what: str, value: int) -> int:
    found = session.scalar(query)
    if found is None:
        raise NotFound(f"{what} {value} does not exist")
    return int(found)


def project_of(session: Session, *, resource: str, value: int) -> int:
    """The project of the resource a route's path names (``resource`` is the path parameter:
    ``project_id``, ``video_id``, ``track_id``, ...); 404 when it does not exist."""
    if resource == "project_id":
        return value
    if resource == "job_id":
        job = get_or_404(session, Job, value, what="job")
        subject = next((key for key in _JOB_SUBJECTS if key in job.payload), None)
        if subject is None:
            raise NotFound(f"job {value} belongs to no project")
        return project_of(session, resource=subject, value=int(job.payload[subject]))
    what, query = _OWNERS[resource]
    return _scalar_or_404(session, query(value), what, value)


def _via_video(model: Any) -> Callable[[int], Any]:
    """The query of the project of a ``model`` row, through its ``video_id``."""
    return lambda v: (
        select(Video.project_id).join(model, model.video_id == Video.id).where(model.id == v)
    )


_OWNERS: dict[str, tuple[str, Callable[[int], Any]]] = {
    "video_id": ("video", lambda v: select(Video.project_id).where(Video.id == v)),
    "track_id": ("track", _via_video(Track)),
    "object_id": ("object", _via_video(VideoObject)),
    "suggestion_id": ("suggestion", _via_video(Suggestion)),
    "task_id": ("task", lambda v: select(Task.project_id).where(Task.id == v)),
    "export_id": ("export", lambda v: select(Export.project_id).where(Export.id == v)),
    "import_id": ("import", lambda v: select(Import.project_id).where(Import.id == v)),
}
"""Path parameter -> (its name in messages, the query of its project id)."""
_JOB_SUBJECTS = ("video_id", "track_id", "export_id", "import_id")
RESOURCES = ("project_id", "job_id", *_OWNERS)


def role_in(session: Session, *, user_id: int, project_id: int) -> str | None:
    """The user's role in the project, or None when they are not a member."""
    found = session.get(ProjectMember, (project_id, user_id))
    return found.role if found is not None else None


def list_members(session: Session, *, project_id: int) -> list[ProjectMember]:
    get_project(session, project_id=project_id)
    return list(
        session.scalars(
            select(ProjectMember)
            .where(ProjectMember.project_id == project_id)
            .order_by(ProjectMember.user_id)
        )
    )


def add_member(
    session: Session, *, project_id: int, username: str, role: str, added_by: int | None
) -> ProjectMember:
    """Make ``username`` a member of the project (the caller commits); 422 for an unknown
    user, 409 when they are one already."""
    get_project(session, project_id=project_id)
    user = session.scalar(select(User).where(User.username == username))
    if user is None:
        raise Unprocessable(f"there is no user named {username!r}")
    existing = session.get(ProjectMember, (project_id, user.id))
    if existing is not None:
        raise Conflict(
            f"{username} is already a member of project {project_id} as {existing.role}; "
            "change the role with PATCH"
        )
    row = ProjectMember(
        project_id=project_id, user_id=user.id, role=role, added_by=added_by, added_at=utcnow()
    )
    session.add(row)
    session.flush()
    return row


def _membership(session: Session, project_id: int, user_id: int) -> ProjectMember:
    get_project(session, project_id=project_id)
    found = session.get(ProjectMember, (project_id, user_id), with_for_update=True)
    if found is None:
        raise NotFound(f"user {user_id} is not a member of project {project_id}")
    return found


def _keep_a_lead(session: Session, project_id: int, leaving: ProjectMember) -> None:
    """409 when ``leaving`` is the project's last lead (leads are locked in id order, so two
    leads demoting each other at once cannot both succeed, nor deadlock)."""
    if leaving.role != "lead":
        return
    leads = session.scalars(
        select(ProjectMember.user_id)
        .where(ProjectMember.project_id == project_id, ProjectMember.role == "lead")
        .order_by(ProjectMember.user_id)
        .with_for_update()
    ).all()
    if len(leads) <= 1:
        raise Conflict(f"{leaving.user.username} is the last lead of project {project_id}")


def change_role(session: Session, *, project_id: int, user_id: int, role: str) -> ProjectMember:
    """Give a member another role in the project (the caller commits); tasks they can no
    longer do there go back to the queue. 409 for the last lead."""
    found = _membership(session, project_id, user_id)
    if role != "lead":
        _keep_a_lead(session, project_id, found)
    if not has_role(role, "reviewer"):
        release_held(session, user=found.user, kinds=("review",), project_id=project_id)
    found.role = role
    return found


def remove_member(session: Session, *, project_id: int, user_id: int) -> None:
    """Take the user out of the project (the caller commits): the tasks they hold there go
    back to the queue; their work stays. 409 for the last lead."""
    found = _membership(session, project_id, user_id)
    _keep_a_lead(session, project_id, found)
    release_held(session, user=found.user, project_id=project_id)
    session.delete(found)
