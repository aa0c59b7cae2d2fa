"""TAP-Vid dataset imports into a project (lead only). Pickles are loaded by a restricted
unpickler that runs no code from the file; a single pickle naming anything else is a 422."""

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, UploadFile

from server.api.deps import Db, LeadOfProject, LeadOnImport, State
from server.api.uploads import receive_upload
from server.db.models import UPLOAD_GRACE, Import, utcnow
from server.ids import Id
from server.schemas.exports import DatasetFormat
from server.schemas.imports import ImportPublic
from server.services import imports

NO_IMPORT_JOB = (
    "the import has no job: its upload did not finish (the server stopped while storing the "
    "file), or its job was removed; upload the file again"
)

router = APIRouter(tags=["imports"])


def import_public(row: Import) -> ImportPublic:
    job = row.job
    if job is not None:
        status, progress, error = job.status, job.progress, job.error
    elif row.created_at > utcnow() - UPLOAD_GRACE:  # its file is being stored
        status, progress, error = "queued", 0.0, None
    else:
        status, progress, error = "failed", 0.0, NO_IMPORT_JOB
    return ImportPublic(
        id=row.id,
        project_id=row.project_id,
        format=row.format,  # type: ignore[arg-type]
        filename=row.filename,
        track_state=row.track_state,  # type: ignore[arg-type]
        status=status,  # type: ignore[arg-type]
        progress=progress,
        error=error,
        summary=row.summary,
        created_at=row.created_at,
    )


@router.post("/projects/{project_id}/imports", response_model=ImportPublic, status_code=202)
def create_import(
    project_id: Id,
    user: LeadOfProject,
    state: State,
    db: Db,
    file: Annotated[
        UploadFile, File(description="A pickle; for tapvid-kinetics a zip of the shard files")
    ],
    fmt: Annotated[DatasetFormat, Form(alias="format")],
    track_state: Annotated[Literal["accepted", "draft"], Form()] = "accepted",
) -> ImportPublic:
    """Import a TAP-Vid dataset: its videos become videos, its tracks imported tracks (in
    ``track_state``). Checked in the background: poll ``GET /api/imports/{id}``; a bad
    dataset ends ``failed`` with the problem in ``error`` and stores nothing."""
    target = receive_upload(
        file,
        media=state.media,
        suffix=".zip" if fmt == "tapvid-kinetics" else ".pkl",
        limit_mb=state.settings.max_upload_mb,
    )
    with db.write() as session:
        row = import_public(
            imports.create_import(
                session,
                media=state.media,
                project_id=project_id,
                fmt=fmt,
                upload=target,
                filename=file.filename or "dataset",
                track_state=track_state,
                user=user,
            )
        )
    state.workers.wake()
    return row


@router.get("/imports/{import_id}", response_model=ImportPublic)
def get_import(import_id: Id, _: LeadOnImport, db: Db) -> ImportPublic:
    """An import's status, progress, error and, once stored, ``summary`` (video ids, tracks)."""
    with db.read() as session:
        return import_public(imports.get_import(session, import_id=import_id))
