"""TAP-Vid exports, imports and project statistics: the requests (checked, stored, queued).

The work itself is in ``server.datasets`` (run by the ``export`` and ``import`` jobs). An
export or import row's status, progress and error are those of its job.
"""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from model.tapvid import DatasetStats
from model.tapvid.errors import TapVidFormatError
from model.tapvid.safe_pickle import ForbiddenGlobal, scan_globals
from server.datasets import TrackSelection, project_stats
from server.db.models import Export, Import, User, Video
from server.errors import Conflict, Gone, NotFound, Unprocessable
from server.jobs.outbox import enqueue
from server.media import MediaStore
from server.schemas.exports import ExportCreate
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
    export = session.get(Export, export_id)
    if export is None:
        raise NotFound(f"export {export_id} does not exist")
    return export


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
    shutil.rmtree(media.export_dir(export_id), ignore_errors=True)


def export_file(session: Session, *, media: MediaStore, export_id: int) -> Path:
    """The finished export's file; 409 while it runs or when it failed, 410 once retention
    (``server.datasets.prune_exports``) deleted it."""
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
    path = media.export_dir(export_id) / export.filename
    if not path.exists():
        raise NotFound(f"the file of export {export_id} is no longer stored")
    return path


def create_import(
    session: Session,
    *,
    media: MediaStore,
    project_id: int,
    fmt: str,
    upload: Path,
    filename: str,
    track_state: str,
    user: User | None,
) -> Import:
    """Store ``upload`` (inside the media store: a pickle; for kinetics a zip of shards, or
    from the CLI a folder of them) and queue its import. The upload is consumed.

    A single pickle is scanned first (``safe_pickle.scan_globals``): one that names anything
    but numpy's array builders is refused with a 422 and never stored (other faults, such as
    a truncated file, are the job's to report with the rest of the validation). The scan runs before
    the session's first statement, so no write transaction waits on it.
    """
    try:
        name = _source_name(fmt, upload)
        if name == "source.pkl":
            _scan_pickle(upload)
        get_project(session, project_id=project_id)
        row = Import(
            project_id=project_id,
            format=fmt,
            filename=Path(filename.replace("\\", "/")).name[:255] or "dataset",
            track_state=track_state,
            created_by=user.id if user else None,
        )
        session.add(row)
        session.flush()
        folder = media.import_dir(row.id)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        os.replace(upload, folder / name)
        row.job_id = enqueue(session, "import", {"import_id": row.id}).id
        try:
            session.commit()
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return row
    finally:
        if upload.is_dir():
            shutil.rmtree(upload, ignore_errors=True)
        else:
            upload.unlink(missing_ok=True)


def _source_name(fmt: str, upload: Path) -> str:
    """Where the upload goes in the import's folder; 422 for the wrong kind of file."""
    if fmt != "tapvid-kinetics":
        if upload.is_dir() or zipfile.is_zipfile(upload):
            raise Unprocessable(f"{fmt} is one pickle file, not a zip or a folder")
        return "source.pkl"
    if upload.is_dir():
        return "shards"
    if not zipfile.is_zipfile(upload):
        raise Unprocessable(
            "tapvid-kinetics is a set of shard files (0000_of_0010.pkl ...): upload a zip of them"
        )
    return "source.zip"


def _scan_pickle(upload: Path) -> None:
    try:
        with upload.open("rb") as f:
            scan_globals(f)
    except ForbiddenGlobal as exc:
        raise Unprocessable(f"the file is not a TAP-Vid pickle: {exc}") from exc
    except TapVidFormatError:
        pass  # not a whole pickle: the import job says so, as for every other fault


def get_import(session: Session, *, import_id: int) -> Import:
    row = session.get(Import, import_id)
    if row is None:
        raise NotFound(f"import {import_id} does not exist")
    return row


def stats(
    session: Session, *, project_id: int, tracks: TrackSelection
) -> tuple[dict[str, Any], DatasetStats]:
    """The project's dataset statistics, JSON-ready and for ``model.tapvid.plots``."""
    get_project(session, project_id=project_id)
    return project_stats(session, project_id=project_id, tracks=tracks)
