"""The TAP-Net job kind ``score``, and the model's loading and lock that ``prelabel``
(``server.jobs.prelabel_jobs``) shares.

Jobs run the model in a worker thread through :class:`model.tapnet.TapNetPredictor`, loaded
once per process (the ``model_checkpoint`` setting, default the shipped checkpoint) with
torch limited to ``model_threads`` threads, and one prediction at a time, so jobs never
multiply torch's threads. torch is imported on the first such job, not with the server.
Frames are read already resized to the model's square resolution (what the predictor would
do with full-size frames), so a long 1080p video costs 256x256 frames of memory.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from server.db.models import ReviewRound, Track, TrackScore, Video
from server.jobs.context import JobContext
from server.jobs.media_jobs import read_frame
from server.services.scores import score_track

if TYPE_CHECKING:
    from model.tapnet import TapNetPredictor

_LOCK = threading.Lock()  # one load, and one prediction at a time, per process
_PREDICTORS: dict[str, TapNetPredictor] = {}


def predictor(checkpoint: Path | None, threads: int) -> TapNetPredictor:
    """The process's predictor for ``checkpoint`` (call with ``_LOCK`` held)."""
    import torch

    from model.tapnet import TapNetPredictor

    key = str(checkpoint or "")
    if key not in _PREDICTORS:
        torch.set_num_threads(max(1, threads))
        _PREDICTORS[key] = TapNetPredictor(checkpoint)  # CUDA when present, else the CPU
    return _PREDICTORS[key]


def _video(context: JobContext, video_id: int) -> Video:
    with context.db.read() as session:
        video = session.get(Video, video_id)
        if video is None or video.status != "ready":
            raise LookupError(f"video {video_id} is gone or not ready")
        session.expunge(video)
    return video


def _frames(context: JobContext, video: Video, size: int) -> np.ndarray:
    """Every frame of the video, RGB, resized to ``size x size``: ``[T, size, size, 3]``."""
    assert video.n_frames is not None
    out = np.empty((video.n_frames, size, size, 3), np.uint8)
    for t in range(video.n_frames):
        frame = read_frame(context.media, video.id, t, video.frame_ext)
        out[t] = cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)
    return out


def _predict(
    context: JobContext, video: Video, queries: np.ndarray, progress: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, str | None]:
    """Predictions for ``queries`` ``[N, 3]`` (image pixels) in image pixels, with the
    model's name and checkpoint hash; progress goes from ``progress[0]`` to ``[1]``."""
    assert video.width is not None and video.height is not None
    settings = context.settings
    with _LOCK:
        model = predictor(settings.model_checkpoint, settings.model_threads)
        size = model.size
        frames = _frames(context, video, size)
        context.progress(progress[0] + 0.3 * (progress[1] - progress[0]), force=True)
        scale = np.array([size / video.width, size / video.height])
        scaled = np.concatenate([queries[:, :1], queries[:, 1:] * scale], axis=1)
        points, occluded, confidence = model.predict(frames, scaled)
    points = points / scale
    points[..., 0] = points[..., 0].clip(0, video.width)
    points[..., 1] = points[..., 1].clip(0, video.height)
    return points, occluded, confidence, model.name, model.checkpoint_sha256


def run_score(context: JobContext, payload: dict[str, Any]) -> None:
    """Score one submitted revision of a track (``services.scores.score_track``)."""
    track_id, revision = int(payload["track_id"]), int(payload["revision"])
    with context.db.read() as session:
        if session.scalar(
            select(TrackScore.id).where(
                TrackScore.track_id == track_id, TrackScore.revision == revision
            )
        ):
            return  # scored already (a further round of the same revision)
        track = session.get(Track, track_id)
        round_ = session.get(ReviewRound, int(payload["round_id"]))
        if track is None or round_ is None:
            return  # deleted meanwhile: nothing to score
        annotated = list(round_.points)
        video_id = track.video_id
    video = _video(context, video_id)
    assert video.width is not None and video.height is not None
    first = next((t for t, p in enumerate(annotated) if p is not None), None)
    if first is None:
        predicted = np.zeros((len(annotated), 2))
        occluded = np.ones(len(annotated), bool)
        with _LOCK:  # nothing to predict; the provenance still names the model
            model = predictor(context.settings.model_checkpoint, context.settings.model_threads)
        name, sha = model.name, model.checkpoint_sha256
    else:
        query = np.array([[first, *annotated[first]]], dtype=np.float64)
        points, occ, _, name, sha = _predict(context, video, query, (0.0, 0.9))
        predicted, occluded = points[0], occ[0]
    result = score_track(annotated, predicted, occluded, video.width, video.height)
    with context.db.write() as session:
        session.add(
            TrackScore(
                track_id=track_id, revision=revision, model=name, checkpoint_sha256=sha, **result
            )
        )
        try:
            session.commit()
        except IntegrityError:  # another job scored the same revision meanwhile: keep that
            session.rollback()


def fail_score(context: JobContext, payload: dict[str, Any], error: str) -> None:
    """Nothing to undo: a failed score job leaves the revision unscored (its job says why)."""
