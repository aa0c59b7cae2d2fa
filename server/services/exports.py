"""TAP-Vid exports of a project, the request side (``server.api.routes.exports``): checked,
stored, queued, listed, downloaded and deleted.

The work itself is in ``server.datasets.export`` (run by the ``export`` job,
``server.jobs.dataset_jobs``). An export row's status, progress and error are those of its
job.
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import Export, User, Video
from server.errors import Conflict, Gone, NotFound, Unprocessable
from server.jobs.outbox import enqueue
from server.media import MediaStore, StoredFile
from server.schemas.exports import ExportCreate
from server.services.lookup import get_or_404
from server.services.projects import get_project


def check_export_videos(session: Session, *, project_id: int, video_ids: list[int]) -> list[int]:
    """``video_ids`` sorted and deduplicated; 422 for one not in the project, 409 while one
    is not ready."""
    videos = {
        v.id: v for v in session.scalars(select(Video).where(Video.project_id == project_id)).all()
    }
    foreign = sorted(set(video_ids) - set(videos))
    if foreign:
        raise Unprocessable(
            f"videos {', '.join(map(str, foreign))} are not videos of project {project_id}"
        )
    waiting = sorted(i for i in set(video_ids) if videos[i].status != "ready")
    if waiting:
        raise Conflict(f"videos {', '.join(map(str, waiting))} are not ready yet")
    return sorted(set(video_ids))


def export_filename(project_id: int, fmt: str, resolution: int | str) -> str:
    suffix = ".zip" if fmt == "tapvid-kinetics" else ".pkl"
    return f"project-{project_id}-{fmt}-{resolution}{suffix}"


def create_export(
    session: Session, *, project_id: int, data: ExportCreate, user: User | None
) -> Export:
    """Queue an export of the project's videos (all, or ``data.videos``)."""
    get_project(session, project_id=project_id)
    video_ids = None
    if data.videos is not None:
        video_ids = check_export_videos(session, project_id=project_id, video_ids=data.videos)
    export = Export(
        project_id=project_id,
        format=data.format,
        resolution=str(data.resolution),
        tracks=data.tracks,
        video_ids=video_ids,
        shards=data.shards,
        filename=export_filename(project_id, data.format, data.resolution),
        created_by=user.id if user else None,
    )
    session.add(export)
    session.flush()
    export.job_id = enqueue(session, "export", {"export_id": export.id}).id
    session.commit()
    return export


def get_export(session: Session, *, export_id: int) -> Export:
    return get_or_404(session, Export, export_id, what="export")


def list_exports(session: Session, *, project_id: int) -> list[Export]:
    """The project's exports, newest first."""
    get_project(session, project_id=project_id)
    return list(
        session.scalars(
            select(Export).where(Export.project_id == project_id).order_by(Export.id.desc())
        ).all()
    )


def delete_export(session: Session, *, media: MediaStore, export_id: int) -> None:
    """Forget an export and delete its file; 409 while its job is queued or running (the
    job would write the file again)."""
    export = get_export(session, export_id=export_id)
    job = export.job
    if job is not None and job.status in ("queued", "running"):
        raise Conflict(f"export {export_id} is {job.status}; delete it once it is done or failed")
    session.delete(export)
    session.commit()
    media.remove_export(export_id)


def export_file(session: Session, *, media: MediaStore, export_id: int) -> StoredFile:
    """The finished export's file; 409 while it runs or when it failed, 410 once retention
    (``server.datasets.export.prune_exports``) deleted it."""
    export = get_export(session, export_id=export_id)
    if export.removed_at is not None:
        raise Gone(
            f"the file of export {export_id} was deleted on "
            f"{export.removed_at:%Y-%m-%d %H:%M} UTC: only the newest exports of a project keep "
            "their files (setting TAPVID_EXPORTS_KEEP); export again"
        )
    job = export.job
    if job is None or job.status == "failed":
        error = job.error if job is not None else "its job is gone"
        raise Conflict(f"export {export_id} failed: {error}")
    if job.status != "done":
        raise Conflict(
            f"export {export_id} is not finished yet ({job.status}, {job.progress:.0%}); "
            f"poll GET /api/exports/{export_id}"
        )
    stored = media.export_file(export_id, export.filename)
    if stored is None:
        raise NotFound(f"the file of export {export_id} is no longer stored")
    return stored
