"""Projects: a team's set of videos and its annotation settings (K objects, M points)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import Project, ProjectMember, User
from server.errors import Conflict
from server.schemas.projects import ProjectCreate, ProjectUpdate
from server.services.lookup import get_or_404


def create_project(
    session: Session, *, data: ProjectCreate, user: User | None, leads: tuple[int, ...] = ()
) -> Project:
    """A new project whose first leads (members with the lead role) are ``user`` and the
    users ``leads``."""
    _check_name_free(session, name=data.name)
    project = Project(**data.model_dump(), created_by=user.id if user else None)
    session.add(project)
    session.flush()
    for user_id in dict.fromkeys(((user.id,) if user else ()) + leads):
        session.add(
            ProjectMember(
                project_id=project.id, user_id=user_id, role="lead", added_by=project.created_by
            )
        )
    session.commit()
    return project


def list_projects(session: Session, *, user_id: int) -> list[tuple[Project, str]]:
    """The projects ``user_id`` is a member of, with their role in each."""
    rows = session.execute(
        select(Project, ProjectMember.role)
        .join(ProjectMember, ProjectMember.project_id == Project.id)
        .where(ProjectMember.user_id == user_id)
        .order_by(Project.id)
    )
    return [(project, role) for project, role in rows]


def get_project(session: Session, *, project_id: int) -> Project:
    project = get_or_404(session, Project, project_id, what="project")
    return project


def update_project(session: Session, *, project_id: int, data: ProjectUpdate) -> Project:
    """Change the settings given in ``data``; the others stay."""
    project = get_project(session, project_id=project_id)
    if data.name is not None and data.name != project.name:
        _check_name_free(session, name=data.name)
    for name, value in data.model_dump(exclude_none=True).items():
        setattr(project, name, value)
    session.commit()
    return project


def _check_name_free(session: Session, *, name: str) -> None:
    """409 when another project has this name (names are unique: a rename is refused as a
    new project would be, not left to the database's constraint)."""
    if session.scalar(select(Project.id).where(Project.name == name)) is not None:
        raise Conflict(f"a project named {name!r} already exists")
