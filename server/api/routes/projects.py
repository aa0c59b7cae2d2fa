"""Projects."""

from fastapi import APIRouter

from server.api.deps import CurrentUser, Lead, ReadSession, WriteSession
from server.schemas import ProjectCreate, ProjectPublic
from server.services import projects

router = APIRouter(tags=["projects"])


@router.post("/projects", response_model=ProjectPublic, status_code=201)
def create_project(body: ProjectCreate, user: Lead, writes: WriteSession) -> ProjectPublic:
    """Create a project."""
    return ProjectPublic.model_validate(projects.create_project(writes, data=body, user=user))


@router.get("/projects", response_model=list[ProjectPublic])
def list_projects(_: CurrentUser, reads: ReadSession) -> list[ProjectPublic]:
    """Every project."""
    return [ProjectPublic.model_validate(p) for p in projects.list_projects(reads)]


@router.get("/projects/{project_id}", response_model=ProjectPublic)
def get_project(project_id: int, _: CurrentUser, reads: ReadSession) -> ProjectPublic:
    """One project."""
    return ProjectPublic.model_validate(projects.get_project(reads, project_id=project_id))
