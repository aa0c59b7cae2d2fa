"""The model's loading and lock that the TAP-Net job kinds (``prelabel`` and ``accept``,
``server.jobs.prelabel_jobs``) share. (``score`` does not use the model:
``server.jobs.score_jobs``.)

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
from typing import TYPE_CHECKING

import cv2
import numpy as np

from server.db.models import Video
from server.jobs.context import JobContext
from server.jobs.media_jobs import read_frame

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
