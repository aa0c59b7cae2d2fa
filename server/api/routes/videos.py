"""Videos: upload (multipart field ``file``), state with ingest/flow progress, frames, and
deletion (lead)."""

from typing import Annotated

from fastapi import APIRouter, File, Request, Response, UploadFile

from server.api.deps import Db, InProject, LeadOfProject, LeadOnVideo, OnVideo, State
from server.api.uploads import receive_upload
from server.errors import error_responses
from server.ids import Id
from server.schemas.videos import VideoPublic
from server.services import videos

router = APIRouter(tags=["videos"])


@router.post(
    "/projects/{project_id}/videos",
    response_model=VideoPublic,
    status_code=202,
    responses=error_responses(415),
)
def upload_video(
    project_id: Id,
    user: LeadOfProject,
    state: State,
    file: Annotated[UploadFile, File(description="A video file, or a zip of numbered images")],
) -> VideoPublic:
    """Upload a video; it is checked now and decoded in the background (poll its status)."""
    target = receive_upload(
        file,
        media=state.media,
        suffix="." + (file.filename or "").rsplit(".", 1)[-1],
        limit_mb=state.settings.max_upload_mb,
    )
    with state.db.write() as session:
        video, _ = videos.add_video(
            session,
            media=state.media,
            settings=state.settings,
            project_id=project_id,
            upload=target,
            filename=file.filename or "video",
            user=user,
        )
    state.workers.wake()
    return VideoPublic.model_validate(video)


@router.get("/projects/{project_id}/videos", response_model=list[VideoPublic])
def list_videos(project_id: Id, _: InProject, db: Db) -> list[VideoPublic]:
    """The project's videos with their processing state."""
    with db.read() as session:
        return [
            VideoPublic.model_validate(v)
            for v in videos.list_videos(session, project_id=project_id)
        ]


@router.delete(
    "/videos/{video_id}",
    status_code=204,
    responses={202: {"description": "Its ingest is being cancelled; the video goes with it"}},
)
def delete_video(video_id: Id, _: LeadOnVideo, state: State, discard: bool = False) -> Response:
    """Delete a video, its frames and flow: 204. While its frames are decoded, 202: the
    ingest is cancelled and the video goes when it stops (within a second). 409 while its
    flow is computed, or while people's annotations are on it unless ``discard=true``
    (they go with it)."""
    with state.db.write() as session:
        gone = videos.delete_video(session, media=state.media, video_id=video_id, discard=discard)
    return Response(status_code=204 if gone else 202)


@router.get("/videos/{video_id}", response_model=VideoPublic)
def get_video(video_id: Id, _: OnVideo, db: Db) -> VideoPublic:
    """One video: size, frame count, ingest and flow progress."""
    with db.read() as session:
        return VideoPublic.model_validate(videos.get_video(session, video_id=video_id))


@router.get(
    "/videos/{video_id}/frames/{t}",
    response_class=Response,
    responses={
        200: {"content": {"image/jpeg": {}, "image/png": {}}},
        304: {"description": "Not modified"},
    },
)
def get_frame(video_id: Id, t: int, request: Request, _: OnVideo, state: State, db: Db) -> Response:
    """Frame ``t`` (decode order, from 0) at the stored resolution; immutable. JPEG, or PNG
    for videos imported from TAP-Vid datasets (their frames are kept losslessly). Served by
    the API wherever the media are (a folder, or S3)."""
    with db.read() as session:
        frame = videos.frame(session, video_id=video_id, t=t)
    headers = {"ETag": frame.etag, "Cache-Control": "private, max-age=31536000, immutable"}
    if request.headers.get("If-None-Match") == frame.etag:
        return Response(status_code=304, headers=headers)
    return Response(frame.read(state.media), media_type=frame.media_type, headers=headers)
