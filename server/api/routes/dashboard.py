"""The lead's dashboard: progress per stage and video, active time, clicks, rounds."""

from typing import Any, Literal

from fastapi import APIRouter, Response

from server.api.deps import Db, LeadOfProject
from server.ids import Id
from server.services import accounting

router = APIRouter(tags=["dashboard"])


@router.get("/projects/{project_id}/dashboard")
def dashboard(project_id: Id, _: LeadOfProject, db: Db) -> dict[str, Any]:
    """Progress and accounting figures of the project (see ``services.accounting``)."""
    with db.write() as session:
        return accounting.dashboard(session, project_id=project_id)


@router.get(
    "/projects/{project_id}/dashboard.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}}},
)
def dashboard_csv(
    project_id: Id,
    _: LeadOfProject,
    db: Db,
    table: Literal["videos", "time", "users"] = "videos",
) -> Response:
    """The dashboard as CSV: a row per video, or (``table=time``) per user, task and stage, or
    (``table=users``) per user."""
    with db.write() as session:
        data = accounting.dashboard(session, project_id=project_id)
    return Response(
        accounting.dashboard_csv(data, table=table),
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="project-{project_id}-{table}.csv"'},
    )
