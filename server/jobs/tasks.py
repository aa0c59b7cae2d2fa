"""What each kind of job does. The only server code that does media work for jobs."""

from __future__ import annotations

from typing import Any

from sqlalchemy import update

from server.datasets import fail_export, fail_import, run_export, run_import
from server.db.models import Video
from server.ingest import decode_to_frames
from server.jobs.queue import JobContext, JobKind, register


def _set_video(context: JobContext, video_id: int, **values: Any) -> None:
    with context.db.write() as session:
        session.execute(update(Video).where(Video.id == video_id).values(**values))
        session.commit()


def run_ingest(context: JobContext, payload: dict[str, Any]) -> None:
    """Decode the stored source of a video into frames; the video ends ``ready``."""
    video_id = int(payload["video_id"])
    source = context.media.source_path(video_id)
    if source is None:
        raise FileNotFoundError("the uploaded file is missing from the media store")
    _set_video(context, video_id, status="processing", progress=0.0, error=None)

    def progress(fraction: float) -> None:
        _set_video(context, video_id, progress=fraction)
        context.progress(fraction, force=True)

    settings = context.settings
    result = decode_to_frames(
        source,
        context.media.frames_dir(video_id),
        max_height=settings.max_frame_height,
        max_frames=settings.max_frames,
        jpeg_quality=settings.jpeg_quality,
        image_fps=settings.image_fps,
        max_bytes=settings.max_upload_mb * 2**20,
        on_progress=progress,
    )
    _set_video(
        context,
        video_id,
        status="ready",
        progress=1.0,
        n_frames=result.n_frames,
        width=result.width,
        height=result.height,
        fps=result.fps,
        source_width=result.source_width,
        source_height=result.source_height,
    )


def fail_ingest(context: JobContext, payload: dict[str, Any], error: str) -> None:
    video_id = int(payload["video_id"])
    context.media.remove_video(video_id)  # nothing half-stored: frames and source go
    _set_video(context, video_id, status="failed", error=error)


register("ingest", JobKind(run=run_ingest, on_failed=fail_ingest))
register("export", JobKind(run=run_export, on_failed=fail_export))
register("import", JobKind(run=run_import, on_failed=fail_import))
