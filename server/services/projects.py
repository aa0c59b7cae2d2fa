"""Projects: a team's set of videos and its annotation settings (K objects, M points)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import Project, User
from server.errors import Conflict, NotFound
from server.schemas import ProjectCreate, ProjectUpdate


def create_project(session: Session, *, data: ProjectCreate, user: User | None) -> Project:
    if session.scalar(select(Project.id).where(Project.name == data.name)) is not None:
        raise Conflict(f"a project named {data.name!r} already exists")
    project = Project(**data.model_dump(), created_by=user.id if user else None)
    session.add(project)
    session.commit()
    return project


def list_projects(session: Session) -> list[Project]:
    return list(session.scalars(select(Project).order_by(Project.id)))


def get_project(session: Session, *, project_id: int) -> Project:
    project = session.get(Project, project_id)
    if project is None:
        raise NotFound(f"project {project_id} does not exist")
    return project


def update_project(session: Session, *, project_id: int, data: ProjectUpdate) -> Project:
    """Change the settings given in ``data``; the others stay."""
    project = get_project(session, project_id=project_id)
    for name, value in data.model_dump(exclude_none=True).items():
        setattr(project, name, value)
    session.commit()
    return project
