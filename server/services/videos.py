"""Videos: registering an upload (checked, stored, ingest queued), reading state and frames,
and deleting one (a lead's wrong upload; with its annotations only when asked)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path, PurePath
from typing import Any, Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.config import Settings
from server.db.models import Job, Track, User, Video, VideoObject
from server.errors import Conflict, NotFound, error_with_status
from server.ingest import IngestError, probe
from server.jobs.queue import enqueue
from server.media import FRAME_MEDIA_TYPES, MediaStore
from server.services.projects import get_project


def add_video(
    session: Session,
    *,
    media: MediaStore,
    settings: Settings,
    project_id: int,
    upload: Path,
    filename: str,
    user: User | None,
) -> tuple[Video, Job]:
    """Check ``upload`` (a file inside the store's uploads), store it and queue its ingest.

    The upload is consumed: moved into the video's folder, or deleted when it is rejected.
    """
    try:
        get_project(session, project_id=project_id)
        try:
            info = probe(upload, max_bytes=settings.max_upload_mb * 2**20)
        except IngestError as exc:
            raise error_with_status(exc.status, f"{filename}: {exc.message}") from exc
        name = PurePath(filename.replace("\\", "/")).name[:255] or "video"
        video = Video(
            project_id=project_id,
            name=name,
            source_kind=info.kind,
            status="queued",
            created_by=user.id if user else None,
        )
        session.add(video)
        session.flush()
        folder = media.video_dir(video.id)
        folder.mkdir(parents=True, exist_ok=True)
        os.replace(upload, folder / f"source{_suffix(filename, info.kind)}")
        job = enqueue(session, "ingest", {"video_id": video.id})
        try:
            session.commit()
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return video, job
    finally:
        upload.unlink(missing_ok=True)


def _suffix(filename: str, kind: str) -> str:
    if kind == "images":
        return ".zip"
    suffix = PurePath(filename).suffix.lower()
    return suffix if suffix.isascii() and suffix[1:].isalnum() and len(suffix) <= 6 else ".bin"


def list_videos(session: Session, *, project_id: int) -> list[Video]:
    get_project(session, project_id=project_id)
    return list(
        session.scalars(select(Video).where(Video.project_id == project_id).order_by(Video.id))
    )


VideoLock = Literal["keep", "change"]
# The video row's lock until the transaction ends (PostgreSQL; SQLite has one writer):
# "keep" (FOR KEY SHARE): it cannot be deleted meanwhile, though others may add to it too,
# for a write that adds rows to the video; "change" (FOR UPDATE): nobody else keeps or
# changes it meanwhile, to delete it or to count what it has before adding more.
_LOCKS: dict[str | None, Any] = {None: None, "keep": {"key_share": True}, "change": True}


def get_video(session: Session, *, video_id: int, lock: VideoLock | None = None) -> Video:
    """The video, or 404 when there is none (``lock``: see ``VideoLock``)."""
    video = session.get(Video, video_id, with_for_update=_LOCKS[lock])
    if video is None:
        raise NotFound(f"video {video_id} does not exist")
    return video


def ready_video(session: Session, *, video_id: int, lock: VideoLock | None = None) -> Video:
    """The video, or 409 while it is not ingested yet (``lock``: see ``VideoLock``)."""
    video = get_video(session, video_id=video_id, lock=lock)
    if video.status != "ready" or video.n_frames is None:
        raise Conflict(f"video {video_id} is not ready yet (status {video.status})")
    return video


def frame_file(session: Session, *, media: MediaStore, video_id: int, t: int) -> tuple[Path, str]:
    """Frame ``t``'s file and its media type (JPEG, or PNG for imported videos)."""
    video = ready_video(session, video_id=video_id)
    assert video.n_frames is not None
    if not 0 <= t < video.n_frames:
        raise NotFound(f"frame {t} is outside video {video_id} (0..{video.n_frames - 1})")
    return media.frame_path(video_id, t, video.frame_ext), FRAME_MEDIA_TYPES[video.frame_ext]


def delete_video(
    session: Session, *, media: MediaStore, video_id: int, discard: bool = False
) -> None:
    """Delete a video with its frames, flow, tasks and everything made on it.

    409 while it is being ingested or its flow computed (a job is writing its files), and,
    unless ``discard``, when people have annotated it (objects or tracks): then its tracks
    with every revision, its objects and the active time recorded on it go too.
    """
    video = get_video(session, video_id=video_id, lock="change")
    flow_busy = video.status == "ready" and video.flow_status in ("pending", "running")
    if video.status in ("queued", "processing") or flow_busy:
        raise Conflict(
            f"video {video_id} is being processed (frames {video.status}, flow "
            f"{video.flow_status}); delete it once that has finished or failed"
        )
    if not discard:
        tracks = session.scalar(select(func.count()).where(Track.video_id == video_id))
        objects = session.scalar(select(func.count()).where(VideoObject.video_id == video_id))
        if tracks or objects:
            raise Conflict(
                f"video {video_id} has {tracks} tracks and {objects} objects; deleting it "
                "deletes them, every revision and the active time recorded on it: pass "
                "discard=true to do so"
            )
    session.delete(video)
    session.commit()
    media.remove_video(video_id)
