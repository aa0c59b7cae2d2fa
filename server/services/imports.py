"""TAP-Vid dataset imports into a project, the request side (``server.api.routes.imports``
and the CLI's ``import``): the upload checked, stored and its import queued.

The work itself is in ``server.datasets.imports`` (run by the ``import`` job,
``server.jobs.dataset_jobs``). An import row's status, progress and error are those of its
job.
"""

from __future__ import annotations

import logging
import shutil
import zipfile
from pathlib import Path

from sqlalchemy import delete, update
from sqlalchemy.orm import Session

from model.tapvid.errors import TapVidFormatError
from model.tapvid.safe_pickle import ForbiddenGlobal, scan_globals
from server.db.models import Import, User
from server.errors import Conflict, Unprocessable
from server.jobs.outbox import enqueue
from server.media import MediaStore
from server.services.lookup import get_or_404
from server.services.projects import get_project

log = logging.getLogger(__name__)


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
    the session's first statement, so no write transaction waits on it, and the file is
    stored between the transaction that adds the import and the one that queues its job: until
    then the import has no job (``import_public`` says ``queued``, then ``failed`` if it never
    gets one).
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
        session.commit()
        import_id = row.id  # a rollback below expires the object
        try:  # stored between two transactions, as a video's file (services.videos.add_video)
            media.store_import(import_id, upload, name)
            job = enqueue(session, "import", {"import_id": import_id})
            found = session.execute(
                update(Import).where(Import.id == import_id).values(job_id=job.id)
            )
            if found.rowcount != 1:  # its project was deleted meanwhile
                raise Conflict(f"import {import_id} was deleted while its file was being stored")
            session.commit()
        except BaseException:
            session.rollback()
            _forget_upload(session, import_id)
            media.remove_import(import_id)
            raise
        session.refresh(row)
        return row
    finally:
        if upload.is_dir():
            shutil.rmtree(upload, ignore_errors=True)
        else:
            upload.unlink(missing_ok=True)


def _forget_upload(session: Session, import_id: int) -> None:
    """Delete the row of an import whose file could not be stored (if it is still there)."""
    try:
        session.execute(delete(Import).where(Import.id == import_id, Import.job_id.is_(None)))
        session.commit()
    except Exception:  # the database is away: the row stays, without a job (failed)
        session.rollback()
        log.exception("could not delete import %d after its upload failed", import_id)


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
    return get_or_404(session, Import, import_id, what="import")
