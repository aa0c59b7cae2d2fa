"""Projects."""

from fastapi import APIRouter

from server.api.deps import CurrentUser, Db, Lead
from server.schemas import ProjectCreate, ProjectPublic, ProjectUpdate
from server.services import projects

router = APIRouter(tags=["projects"])


@router.post("/projects", response_model=ProjectPublic, status_code=201)
def create_project(body: ProjectCreate, user: Lead, db: Db) -> ProjectPublic:
    """Create a project."""
    with db.write() as session:
        return ProjectPublic.model_validate(projects.create_project(session, data=body, user=user))


@router.get("/projects", response_model=list[ProjectPublic])
def list_projects(_: CurrentUser, db: Db) -> list[ProjectPublic]:
    """Every project."""
    with db.read() as session:
        return [ProjectPublic.model_validate(p) for p in projects.list_projects(session)]


@router.get("/projects/{project_id}", response_model=ProjectPublic)
def get_project(project_id: int, _: CurrentUser, db: Db) -> ProjectPublic:
    """One project."""
    with db.read() as session:
        return ProjectPublic.model_validate(projects.get_project(session, project_id=project_id))


@router.patch("/projects/{project_id}", response_model=ProjectPublic)
def update_project(project_id: int, body: ProjectUpdate, _: Lead, db: Db) -> ProjectPublic:
    """Change the project's settings (K, M, box interval, review rounds, lease, idle time)."""
    with db.write() as session:
        return ProjectPublic.model_validate(
            projects.update_project(session, project_id=project_id, data=body)
        )
