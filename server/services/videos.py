"""Videos: registering an upload (checked, stored, ingest queued), reading state and frames,
and deleting one (a lead's wrong upload; with its annotations only when asked)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Literal

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from server.config import Settings
from server.db.models import (
    CANCELLED,
    UNFINISHED_UPLOAD,
    UPLOAD_GRACE,
    Job,
    Track,
    User,
    Video,
    VideoObject,
    utcnow,
)
from server.errors import Conflict, NotFound, error_with_status
from server.ingest import IngestError, Limits, probe
from server.jobs.outbox import enqueue
from server.media import FRAME_MEDIA_TYPES, MediaStore
from server.services.lookup import get_or_404
from server.services.projects import get_project

log = logging.getLogger(__name__)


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
    It is checked before the session's first statement, so no write transaction waits on
    the decoding of its first frame; and it is stored (with media on S3, uploaded) between
    two transactions, one that adds the video, ``queued``, and one that queues its ingest,
    so that no transaction stays open for the upload. A video deleted meanwhile is a 409,
    its file removed again; one whose file was never stored (the process stopped during
    it) is failed later (:func:`unfinished_uploads`).
    """
    try:
        try:
            info = probe(upload, limits=Limits.from_settings(settings))
        except IngestError as exc:
            raise error_with_status(exc.status, f"{filename}: {exc.message}") from exc
        get_project(session, project_id=project_id)
        name = PurePath(filename.replace("\\", "/")).name[:255] or "video"
        video = Video(
            project_id=project_id,
            name=name,
            source_kind=info.kind,
            status="queued",
            created_by=user.id if user else None,
        )
        session.add(video)
        session.commit()
        video_id = video.id  # a rollback below expires the object
        try:
            # Replaces what a crash after deleting this id left.
            media.store_source(video_id, upload, _suffix(filename, info.kind))
            still = update(Video).where(Video.id == video_id, Video.status == "queued")
            if session.execute(still.values(progress=0.0)).rowcount != 1:  # locks the row
                raise Conflict(f"video {video_id} was deleted while its file was being stored")
            job = enqueue(session, "ingest", {"video_id": video_id})
            session.commit()
        except BaseException:
            session.rollback()
            _forget_upload(session, video_id)
            media.remove_video(video_id)
            raise
        return video, job
    finally:
        upload.unlink(missing_ok=True)


def _forget_upload(session: Session, video_id: int) -> None:
    """Delete the row of a video whose file could not be stored (if it is still there)."""
    try:
        session.execute(delete(Video).where(Video.id == video_id, Video.status == "queued"))
        session.commit()
    except Exception:  # the database is away: fail_unfinished_uploads marks it later
        session.rollback()
        log.exception("could not delete video %d after its upload failed", video_id)


def unfinished_uploads(session: Session) -> list[int]:
    """The videos queued for over :data:`UPLOAD_GRACE` with no ingest job: their file was
    never stored, since the process adding them stopped during the upload."""
    cutoff = utcnow() - UPLOAD_GRACE
    waiting = session.scalars(
        select(Video.id).where(Video.status == "queued", Video.created_at < cutoff)
    ).all()
    if not waiting:
        return []
    jobs = session.scalars(select(Job.payload).where(Job.kind == "ingest"))
    ingested = {int(payload.get("video_id", -1)) for payload in jobs}
    return [video_id for video_id in waiting if video_id not in ingested]


def fail_unfinished_uploads(session: Session, video_ids: list[int]) -> int:
    """Mark failed (``UNFINISHED_UPLOAD``) those of :func:`unfinished_uploads` still queued;
    returns how many. The caller commits."""
    failed = session.execute(
        update(Video)
        .where(Video.id.in_(video_ids), Video.status == "queued")
        .values(status="failed", error=UNFINISHED_UPLOAD)
    )
    return failed.rowcount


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
    return get_or_404(session, Video, video_id, what="video", lock=_LOCKS[lock])


def ready_video(session: Session, *, video_id: int, lock: VideoLock | None = None) -> Video:
    """The video, or 409 while it is not ingested yet (``lock``: see ``VideoLock``)."""
    video = get_video(session, video_id=video_id, lock=lock)
    if video.status != "ready" or video.n_frames is None:
        raise Conflict(f"video {video_id} is not ready yet (status {video.status})")
    return video


@dataclass(frozen=True)
class Frame:
    """Frame ``t`` of a ready video: its stored type (``ext``), media type and ETag."""

    video_id: int
    t: int
    ext: str
    media_type: str
    etag: str

    def read(self, media: MediaStore) -> bytes:
        """The frame's file; 404 when the media store has lost it."""
        try:
            return media.read_frame(self.video_id, self.t, self.ext)
        except FileNotFoundError as exc:
            raise NotFound(
                f"frame {self.t} of video {self.video_id} is missing from the media store"
            ) from exc


def frame(session: Session, *, video_id: int, t: int) -> Frame:
    """Frame ``t`` of the video (JPEG, or PNG for imported videos). Its ETag names the video
    row (id and creation time: an id may be given again after a delete) and the frame; a
    ready video's frames never change, so it needs no look at the media store."""
    video = ready_video(session, video_id=video_id)
    assert video.n_frames is not None
    if not 0 <= t < video.n_frames:
        raise NotFound(f"frame {t} is outside video {video_id} (0..{video.n_frames - 1})")
    etag = f'"v{video_id}-{video.created_at:%Y%m%d%H%M%S%f}-f{t}"'
    return Frame(video_id, t, video.frame_ext, FRAME_MEDIA_TYPES[video.frame_ext], etag)


def delete_video(
    session: Session, *, media: MediaStore, video_id: int, discard: bool = False
) -> bool:
    """Delete a video with its frames, flow, tasks and everything made on it; True when it
    is gone, False when its ingest was under way and is being cancelled.

    A video whose frames are queued is deleted with its ingest job. One whose frames are
    being decoded is marked cancelled (``CANCELLED``): its job stops at its next progress
    report and deletes it (until then the row keeps its id, so no new video reuses the
    folder the job writes in). 409 while its flow is computed, and, unless ``discard``, when
    people have annotated it (objects or tracks): then its tracks with every revision, its
    objects and the active time recorded on it go too.
    """
    video = get_video(session, video_id=video_id, lock="change")
    if video.status == "ready" and video.flow_status in ("pending", "running"):
        raise Conflict(
            f"video {video_id} is being processed (frames {video.status}, flow "
            f"{video.flow_status}); delete it once that has finished or failed"
        )
    if video.status == "queued" and not _drop_queued_ingest(session, video_id):
        video.status = "processing"  # a worker took the job meanwhile: cancel it running
    if video.status == "processing":
        video.status, video.error = "failed", CANCELLED
        session.commit()
        return False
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
    return True


def _drop_queued_ingest(session: Session, video_id: int) -> bool:
    """Fail the video's queued ingest job so that no worker takes it; False when a worker
    has already taken it (claiming is a compare-and-set on the job's status)."""
    active = Job.status.in_(("queued", "running"))
    jobs = session.scalars(select(Job).where(Job.kind == "ingest", active))
    for job in jobs:
        if int(job.payload.get("video_id", -1)) == video_id:
            failed = session.execute(
                update(Job)
                .where(Job.id == job.id, Job.status == "queued")
                .values(status="failed", error=CANCELLED)
            )
            return failed.rowcount == 1
    return True
