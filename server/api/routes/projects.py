"""Projects and their members (who may work in a project, in which role)."""

from fastapi import APIRouter, Response

from server.api.deps import CurrentUser, Db, InProject, Lead, LeadOfProject
from server.db.models import ProjectMember
from server.ids import Id
from server.schemas.members import MemberCreate, MemberPublic, MemberUpdate
from server.schemas.projects import ProjectCreate, ProjectPublic, ProjectUpdate
from server.services import members, projects

router = APIRouter(tags=["projects"])


def _public(project: object, role: str | None) -> ProjectPublic:
    return ProjectPublic.model_validate(project).model_copy(update={"role": role})


def _member(row: ProjectMember) -> MemberPublic:
    return MemberPublic(
        user_id=row.user_id,
        username=row.user.username,
        role=row.role,  # type: ignore[arg-type]
        active=row.user.active,
        added_at=row.added_at,
    )


@router.post("/projects", response_model=ProjectPublic, status_code=201)
def create_project(body: ProjectCreate, user: Lead, db: Db) -> ProjectPublic:
    """Create a project (an account with the lead role); you become its first lead."""
    with db.write() as session:
        return _public(projects.create_project(session, data=body, user=user), "lead")


@router.get("/projects", response_model=list[ProjectPublic])
def list_projects(user: CurrentUser, db: Db) -> list[ProjectPublic]:
    """The projects you are a member of, with your role in each."""
    with db.read() as session:
        return [_public(p, role) for p, role in projects.list_projects(session, user_id=user.id)]


@router.get("/projects/{project_id}", response_model=ProjectPublic)
def get_project(project_id: Id, member: InProject, db: Db) -> ProjectPublic:
    """One project."""
    with db.read() as session:
        return _public(projects.get_project(session, project_id=project_id), member.role)


@router.patch("/projects/{project_id}", response_model=ProjectPublic)
def update_project(
    project_id: Id, body: ProjectUpdate, member: LeadOfProject, db: Db
) -> ProjectPublic:
    """Change the project's name or settings (K, M, box interval, review rounds, lease, idle
    time)."""
    with db.write() as session:
        updated = projects.update_project(session, project_id=project_id, data=body)
        return _public(updated, member.role)


@router.get("/projects/{project_id}/members", response_model=list[MemberPublic])
def list_members(project_id: Id, _: InProject, db: Db) -> list[MemberPublic]:
    """Who works in the project, and in which role."""
    with db.read() as session:
        return [_member(m) for m in members.list_members(session, project_id=project_id)]


@router.post("/projects/{project_id}/members", response_model=MemberPublic, status_code=201)
def add_member(project_id: Id, body: MemberCreate, lead: LeadOfProject, db: Db) -> MemberPublic:
    """Add a user to the project with a role there; 409 when they are a member already."""
    with db.write() as session:
        row = members.add_member(
            session, project_id=project_id, username=body.username, role=body.role,
            added_by=lead.id,
        )  # fmt: skip
        session.commit()
        return _member(row)


@router.patch("/projects/{project_id}/members/{user_id}", response_model=MemberPublic)
def change_member(
    project_id: Id, user_id: Id, body: MemberUpdate, _: LeadOfProject, db: Db
) -> MemberPublic:
    """Give a member another role in the project (409 for its last lead); review tasks they
    may no longer do go back to the queue."""
    with db.write() as session:
        row = members.change_role(session, project_id=project_id, user_id=user_id, role=body.role)
        session.commit()
        return _member(row)


@router.delete("/projects/{project_id}/members/{user_id}", status_code=204)
def remove_member(project_id: Id, user_id: Id, _: LeadOfProject, db: Db) -> Response:
    """Take a user out of the project (409 for its last lead): the tasks they hold there go
    back to the queue; their tracks and objects stay."""
    with db.write() as session:
        members.remove_member(session, project_id=project_id, user_id=user_id)
        session.commit()
    return Response(status_code=204)
