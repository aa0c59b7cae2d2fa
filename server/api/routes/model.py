"""The model in the service: pre-label jobs, suggestions and accepting them (a job too),
track scores."""

from typing import Annotated, Literal

from fastapi import APIRouter, Query

from server.api.deps import (
    CreatorOnSuggestion,
    Db,
    OnJob,
    OnSuggestion,
    OnVideo,
    State,
    VisibleTrack,
)
from server.auth import has_role
from server.db.models import Job
from server.errors import Forbidden
from server.ids import Id
from server.schemas.jobs import JobPublic
from server.schemas.model import (
    AcceptIn,
    AcceptOut,
    PrelabelIn,
    PrelabelOut,
    SuggestionPublic,
    TrackScorePublic,
)
from server.services import prelabels, scores
from server.services.lookup import get_or_404

router = APIRouter(tags=["model"])
MODEL_JOBS = ("prelabel", "accept", "score")


@router.post("/videos/{video_id}/prelabels", response_model=PrelabelOut, status_code=202)
def request_prelabels(
    video_id: Id, body: PrelabelIn, user: OnVideo, db: Db, state: State
) -> PrelabelOut:
    """Queue pre-labels (two-stage tracking on the video's flow) for ``points``, or for
    points sampled inside the objects' stage-1 boxes; poll ``GET /api/jobs/{id}``, then
    read ``GET .../suggestions``."""
    with db.write() as session:
        job, queries = prelabels.request_prelabels(session, video_id=video_id, data=body, user=user)
        session.commit()
        out = PrelabelOut(job=JobPublic.model_validate(job), queries=queries)
    state.workers.wake()
    return out


@router.get("/jobs/{job_id}", response_model=JobPublic)
def get_job(job_id: Id, user: OnJob, db: Db) -> JobPublic:
    """A job's status, progress and error: pre-label, accept and score jobs for everyone, the other
    kinds (ingest, flow, export, import) for leads."""
    with db.read() as session:
        job = get_or_404(session, Job, job_id, what="job")
        if job.kind not in MODEL_JOBS and not has_role(user.role, "lead"):
            raise Forbidden(f"job {job_id} is a {job.kind} job; only leads see those")
        return JobPublic.model_validate(job)


@router.get("/videos/{video_id}/suggestions", response_model=list[SuggestionPublic])
def list_suggestions(
    video_id: Id,
    _: OnVideo,
    db: Db,
    status: Literal["open", "accepted"] | None = Query(default=None),
) -> list[SuggestionPublic]:
    """The video's machine-made suggestions (all, or those ``open`` or ``accepted``)."""
    with db.read() as session:
        return [
            SuggestionPublic.model_validate(s)
            for s in prelabels.list_suggestions(session, video_id=video_id, status=status)
        ]


@router.get("/suggestions/{suggestion_id}", response_model=SuggestionPublic)
def get_suggestion(suggestion_id: Id, _: OnSuggestion, db: Db) -> SuggestionPublic:
    """One suggestion: once accepted, ``status`` is ``accepted`` and ``track_id`` its track."""
    with db.read() as session:
        return SuggestionPublic.model_validate(
            prelabels.get_suggestion(session, suggestion_id=suggestion_id)
        )


@router.post("/suggestions/{suggestion_id}/accept", response_model=AcceptOut, status_code=202)
def accept_suggestion(
    suggestion_id: Id, body: AcceptIn, user: CreatorOnSuggestion, db: Db, state: State
) -> AcceptOut:
    """Queue the job that makes the suggestion a draft track: the few keyframes whose track
    assist reproduces the prediction within 1 px at 256x256 scale, with
    ``ENTER``/``EXIT`` where the tracker sees the point appear and disappear. Poll ``GET
    /api/jobs/{id}``; once it is done, ``GET /api/suggestions/{id}`` names the track (its
    ``provenance`` names the suggestion). Asked again while the job is queued or running,
    this answers the same job; 409 once the suggestion is accepted."""
    with db.write() as session:
        job, suggestion = prelabels.request_accept(
            session, suggestion_id=suggestion_id, data=body, user=user
        )
        session.commit()
        out = AcceptOut(
            job=JobPublic.model_validate(job),
            suggestion=SuggestionPublic.model_validate(suggestion),
        )
    state.workers.wake()
    return out


@router.get("/tracks/{track_id}/score", response_model=TrackScorePublic)
def get_score(
    track_id: Id,
    _: VisibleTrack,  # blind annotators
    db: Db,
    revision: Annotated[Id | None, Query(description="default: the current one")] = None,
) -> TrackScorePublic:
    """The model's score of a submitted revision of the track; 404 until it is scored."""
    with db.read() as session:
        return TrackScorePublic.model_validate(
            scores.get_score(session, track_id=track_id, revision=revision)
        )
