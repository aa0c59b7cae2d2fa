"""TAP-Vid exports of a project (lead only): queue one, list and poll them, download the
file (with the bearer token, or by a short-lived link a browser can follow), delete one."""

from fastapi import APIRouter, Request, Response
from fastapi.responses import FileResponse, StreamingResponse

from server.api.deps import (
    Db,
    LeadOnExport,
    LeadSeesExport,
    LeadSeesProject,
    State,
    bearer_token,
    current_user,
)
from server.db.models import Export, User
from server.errors import Unauthorized, error_responses
from server.ids import Id
from server.schemas.exports import DownloadLink, ExportCreate, ExportPublic
from server.services import exports, members, users, visibility

LINK_SECONDS = 60  # a download link works this long (the download itself may take longer)

router = APIRouter(tags=["exports"])


def export_public(export: Export) -> ExportPublic:
    job = export.job
    done = job is not None and job.status == "done" and export.removed_at is None
    return ExportPublic(
        id=export.id,
        project_id=export.project_id,
        format=export.format,  # type: ignore[arg-type]
        resolution=256 if export.resolution == "256" else "native",
        tracks=export.tracks,  # type: ignore[arg-type]
        videos=export.video_ids,
        status=job.status if job is not None else "failed",  # type: ignore[arg-type]
        progress=job.progress if job is not None else 0.0,
        error=job.error if job is not None else "the export's job is gone",
        summary=export.summary,
        download=f"/api/exports/{export.id}/download" if done else None,
        filename=export.filename,
        created_at=export.created_at,
        removed_at=export.removed_at,
    )


@router.post("/projects/{project_id}/exports", response_model=ExportPublic, status_code=202)
def create_export(
    project_id: Id, body: ExportCreate, user: LeadSeesProject, state: State, db: Db
) -> ExportPublic:
    """Queue an export as a TAP-Vid dataset (``tapvid-davis``, ``tapvid-kinetics`` or
    ``tapvid-rgb-stacking``); poll ``GET /api/exports/{id}``, then download it."""
    with db.write() as session:
        export = export_public(
            exports.create_export(session, project_id=project_id, data=body, user=user)
        )
    state.workers.wake()
    return export


@router.get("/projects/{project_id}/exports", response_model=list[ExportPublic])
def list_exports(project_id: Id, _: LeadSeesProject, db: Db) -> list[ExportPublic]:
    """The project's exports, newest first (only the newest ``TAPVID_EXPORTS_KEEP`` finished
    ones keep their files; the others show ``removed_at``)."""
    with db.read() as session:
        return [export_public(e) for e in exports.list_exports(session, project_id=project_id)]


@router.get("/exports/{export_id}", response_model=ExportPublic)
def get_export(export_id: Id, _: LeadOnExport, db: Db) -> ExportPublic:
    """An export's status, progress, error and, once written, its summary."""
    with db.read() as session:
        return export_public(exports.get_export(session, export_id=export_id))


@router.get(
    "/exports/{export_id}/download",
    response_class=FileResponse,
    responses={
        200: {"content": {"application/octet-stream": {}, "application/zip": {}}},
        **error_responses(410),
    },
)
def download_export(
    export_id: Id, request: Request, state: State, db: Db, key: str | None = None
) -> Response:
    """The finished export: a pickle, or for ``tapvid-kinetics`` a zip of the shards. Send
    the bearer token, or ``key`` from ``POST /api/exports/{id}/link``. With media on S3 the
    API streams it from the bucket."""
    with db.read() as session:
        export = exports.get_export(session, export_id=export_id)
        filename, project_id = export.filename, export.project_id
        user = _downloader(request, state, export_id, key)
        members.member(session, user=user, project_id=project_id, role="lead")
        visibility.check_sees_project(session, user=user, project_id=project_id)
        stored = exports.export_file(session, media=state.media, export_id=export_id)
    media_type = "application/zip" if filename.endswith(".zip") else "application/octet-stream"
    if stored.path is not None:
        return FileResponse(stored.path, media_type=media_type, filename=filename)
    headers = {
        "Content-Length": str(stored.size),
        "Content-Disposition": f'attachment; filename="{filename}"',
    }
    return StreamingResponse(stored.chunks(), media_type=media_type, headers=headers)


@router.delete("/exports/{export_id}", status_code=204)
def delete_export(export_id: Id, _: LeadOnExport, state: State, db: Db) -> Response:
    """Forget an export and delete its file (409 while it is queued or running)."""
    with db.write() as session:
        exports.delete_export(session, media=state.media, export_id=export_id)
    return Response(status_code=204)


@router.post(
    "/exports/{export_id}/link", response_model=DownloadLink, responses=error_responses(410)
)
def download_link(export_id: Id, user: LeadSeesExport, state: State, db: Db) -> DownloadLink:
    """A link to the finished export's file that works without the Authorization header for
    a minute, so a browser can save a large file straight to disk."""
    with db.write() as session:
        exports.export_file(session, media=state.media, export_id=export_id)  # 409/410 now
        key, expires = users.issue_key(
            session, user=user, scope=f"export:{export_id}", ttl_seconds=LINK_SECONDS
        )
    return DownloadLink(url=f"/api/exports/{export_id}/download?key={key}", expires_at=expires)


def _downloader(request: Request, state: State, export_id: int, key: str | None) -> User:
    """Who downloads: by the bearer token, or by a link's key."""
    if key is None:
        user = current_user(bearer_token(request), state)
    else:
        with state.db.read() as session:
            try:
                user = users.user_for_token(session, token=key, scope=f"export:{export_id}")
            except Unauthorized as exc:
                raise Unauthorized(
                    f"this download link has expired or is not one for export {export_id}; "
                    "ask for a new one (POST /api/exports/{id}/link)"
                ) from exc
    return user
