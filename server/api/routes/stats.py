"""Dataset statistics of a project (lead only): JSON, and the histograms as a PNG."""

from fastapi import APIRouter, Response

from server.api.deps import Db, LeadSeesProject
from server.datasets.stats import stats_png
from server.ids import Id
from server.schemas.exports import TrackSelection
from server.schemas.stats import ProjectStatsPublic
from server.services import stats

router = APIRouter(tags=["stats"])


@router.get("/projects/{project_id}/stats", response_model=ProjectStatsPublic)
def get_stats(
    project_id: Id, _: LeadSeesProject, db: Db, tracks: TrackSelection = "accepted"
) -> ProjectStatsPublic:
    """Points per video, trajectory diameters (fractions of the image), visible segments,
    occluded fractions and trajectory clusters of the tracks an export would write."""
    with db.read() as session:
        summary, _ = stats.stats(session, project_id=project_id, tracks=tracks)
    return ProjectStatsPublic.model_validate(summary)


@router.get(
    "/projects/{project_id}/stats/plot",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def get_stats_plot(
    project_id: Id, _: LeadSeesProject, db: Db, tracks: TrackSelection = "accepted"
) -> Response:
    """The statistics as histograms (PNG), as a figure for a paper."""
    with db.read() as session:
        _, dataset = stats.stats(session, project_id=project_id, tracks=tracks)
    return Response(stats_png(dataset), media_type="image/png")
