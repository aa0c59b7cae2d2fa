"""The media job bodies: ``ingest`` (decode an upload into frames) and ``flow`` (optical flow
of a ready video), and ``read_frame``, the one reader of stored frames for jobs. The TAP-Net
kinds live in ``server.jobs.prelabel_jobs`` (with the model's loading in
``server.jobs.model_jobs``), the score in ``server.jobs.score_jobs``; the table of kinds is
``server.jobs.registry``."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from sqlalchemy import update

from opticalflow.engines import compute_video_flow, get_engine
from opticalflow.store import FlowStore
from server.db.models import CANCELLED, Video
from server.ingest import Limits, decode_to_frames
from server.jobs.context import JobContext
from server.jobs.outbox import enqueue
from server.media import MediaStore, decode_frame

FLOW_PROGRESS_INTERVAL = 0.25  # s between stored flow_progress updates
FLOW_OFF = "optical flow is switched off (TAPVID_FLOW_ENGINE=off)"


def _set_video(context: JobContext, video_id: int, *, only: Any = None, **values: Any) -> bool:
    """Update the video's row (where ``only`` holds too); False when no row was changed."""
    condition = Video.id == video_id if only is None else (Video.id == video_id) & only
    with context.db.write() as session:
        found = session.execute(update(Video).where(condition).values(**values))
        session.commit()
    return found.rowcount == 1


class IngestCancelled(Exception):
    """A lead deleted the video while its frames were being decoded."""

    def __init__(self, video_id: int) -> None:
        super().__init__(f"video {video_id}: {CANCELLED}")
        self.message = CANCELLED


def run_ingest(context: JobContext, payload: dict[str, Any]) -> None:
    """Decode the stored source of a video into frames; the video ends ``ready``.

    A lead may delete the video meanwhile (``services.videos.delete_video`` marks it
    cancelled): every update here holds only while it is ``processing``, so the job stops
    at its next progress report (a quarter of a second of decoding) and ``fail_ingest``
    removes the video, which keeps its id until then (no other video can take it)."""
    video_id = int(payload["video_id"])
    decoding = Video.status == "processing"
    started = _set_video(
        context,
        video_id,
        only=Video.status.in_(("queued", "processing")),
        status="processing",
        progress=0.0,
        error=None,
    )
    if not started:
        raise IngestCancelled(video_id)
    context.progress(0.0, force=True)  # the first check-in: stops here if it must

    def progress(fraction: float) -> None:
        if not _set_video(context, video_id, only=decoding, progress=fraction):
            raise IngestCancelled(video_id)
        context.progress(fraction, force=True)

    settings = context.settings
    media = context.media
    with (  # with media on S3: the source downloaded, the frames uploaded (at 99 %) after
        media.fetch_source(video_id) as source,
        media.writing_frames(video_id, on_progress=lambda _: progress(0.99)) as frames,
    ):
        result = decode_to_frames(
            source,
            frames,
            max_height=settings.max_frame_height,
            max_frames=settings.max_frames,
            jpeg_quality=settings.jpeg_quality,
            image_fps=settings.image_fps,
            limits=Limits.from_settings(settings),
            on_progress=progress,
        )
    flow_off = settings.flow_engine == "off"
    with context.db.write() as session:  # ready, its flow queued and done: one transaction
        found = session.execute(
            update(Video)
            .where((Video.id == video_id) & decoding)
            .values(
                status="ready",
                progress=1.0,
                n_frames=result.n_frames,
                width=result.width,
                height=result.height,
                fps=result.fps,
                source_width=result.source_width,
                source_height=result.source_height,
                warning=result.warning,
                stated_fps=result.stated_fps,
                flow_status="failed" if flow_off else "pending",
                flow_progress=0.0,
                flow_error=FLOW_OFF if flow_off else None,
            )
        )
        if found.rowcount != 1:  # cancelled while its last frames were written
            session.rollback()
            raise IngestCancelled(video_id)
        if not flow_off:
            enqueue(session, "flow", {"video_id": video_id})
        context.finish(session)
        session.commit()


def fail_ingest(context: JobContext, payload: dict[str, Any], error: str) -> None:
    """Nothing half-stored: frames and source go; the video ends ``failed``, or, when a lead
    cancelled it, is deleted."""
    video_id = int(payload["video_id"])
    context.media.remove_video(video_id)
    with context.db.write() as session:
        video = session.get(Video, video_id)
        if video is not None and video.error == CANCELLED:
            session.delete(video)
        elif video is not None:
            video.status, video.error = "failed", error
        session.commit()


def read_frame(media: MediaStore, video_id: int, t: int, ext: str) -> np.ndarray:
    """Stored frame ``t`` of a video as RGB ``[H, W, 3]`` uint8."""
    try:
        data = media.read_frame(video_id, t, ext)
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"frame {t} of video {video_id} is missing") from exc
    return decode_frame(data, f"frame {t} of video {video_id}")


def _frames(context: JobContext, video_id: int, n_frames: int, ext: str) -> Iterator[np.ndarray]:
    """The stored frames of a video as RGB, one at a time (read ahead where media are on S3)."""
    for t, data in enumerate(context.media.read_frames(video_id, n_frames, ext)):
        yield decode_frame(data, f"frame {t} of video {video_id}")


def run_flow(context: JobContext, payload: dict[str, Any]) -> None:
    """Forward and backward flow of a ready video (the ``flow_engine`` setting's engine) into
    its flow store, with the skips of the ``flow_skips`` setting; the video records which
    engine and preset computed it (``Video.flow_engine``).

    Always starts over: whatever an interrupted attempt left is replaced, and the store is
    marked complete only after its last pair, so a crash never leaves a store that opens.
    With the ``flow_engine`` setting ``off`` the video's flow ends ``failed``, saying so (as
    an ingest does at once then, queueing no flow job).
    """
    video_id = int(payload["video_id"])
    if context.settings.flow_engine == "off":
        _set_video(context, video_id, flow_status="failed", flow_error=FLOW_OFF)
        return
    engine = get_engine(context.settings.flow_engine)
    with context.db.read() as session:
        video = session.get(Video, video_id)
        if video is None or video.status != "ready":
            raise LookupError(f"video {video_id} is gone or not ready")
        n_frames, width, height, ext = video.n_frames, video.width, video.height, video.frame_ext
    assert n_frames is not None and width is not None and height is not None
    _set_video(
        context, video_id, flow_status="running", flow_progress=0.0, flow_error=None,
        flow_engine=None,
    )  # fmt: skip

    written = [0.0]  # when flow_progress was last stored: a pair takes milliseconds at 256 px

    def progress(fraction: float) -> None:
        if time.monotonic() - written[0] >= FLOW_PROGRESS_INTERVAL:
            _set_video(context, video_id, flow_progress=fraction)
            written[0] = time.monotonic()
        context.progress(fraction)

    if n_frames > 1:  # a single frame has no pairs: nothing to follow
        store = FlowStore.create(
            context.media.flow_location(video_id),
            n_frames - 1,
            height,
            width,
            overwrite=True,
            skips=context.settings.skip_intervals,
        )
        frames = _frames(context, video_id, n_frames, ext)
        compute_video_flow(frames, engine, store, on_progress=progress)
    _set_video(
        context,
        video_id,
        flow_status="ready",
        flow_progress=1.0,
        flow_engine=engine.resolved(height, width),
    )


def fail_flow(context: JobContext, payload: dict[str, Any], error: str) -> None:
    video_id = int(payload["video_id"])
    context.media.remove_flow(video_id)
    _set_video(context, video_id, flow_status="failed", flow_error=error)
