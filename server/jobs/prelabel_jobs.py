"""The pre-label job kinds: ``prelabel`` (suggestions for query points) and ``accept`` (one
suggestion made a track).

``prelabel`` runs :class:`model.two_stage.TwoStagePredictor` (the flow both ways from each
query, TAP-Net's global match where the flow lost the point, the refiner) on the video's
stored flow, read as the chains need it, and its frames, decoded as the global stage reads
them (a chunk at a time, resized to the model's resolution there). Before the video's flow
is ready (or with flow switched off) the predictor computes flow itself, at the model's
resolution and in memory. The predictor is loaded once per process, and predictions take
``server.jobs.model_jobs``' lock, one at a time, as the score jobs do.

``accept`` fits the keyframes (``services.prelabels.prepare_accept``: seconds to minutes of
track assist on a long video) and stores the track, ``done`` in the same transaction; a re-run
of a suggestion accepted meanwhile stores nothing more.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from server.db.models import Suggestion, User, Video
from server.jobs.context import JobContext
from server.jobs.media_jobs import read_frame
from server.jobs.model_jobs import _LOCK, _frames, _video, predictor
from server.schemas.model import AcceptIn
from server.services import prelabels
from server.services.tracks import video_flow

if TYPE_CHECKING:
    from model.two_stage import TwoStagePredictor

_TWO_STAGE: dict[str, TwoStagePredictor] = {}


def two_stage(checkpoint: Path | None, threads: int) -> TwoStagePredictor:
    """The process's two-stage predictor on ``checkpoint``'s TAP-Net (call with ``_LOCK``
    held); its refiner is what ``TwoStagePredictor`` loads by default."""
    from model.two_stage import TwoStagePredictor

    key = str(checkpoint or "")
    if key not in _TWO_STAGE:
        _TWO_STAGE[key] = TwoStagePredictor(predictor(checkpoint, threads))
    return _TWO_STAGE[key]


class StoredFrames:
    """A ready video's frames ``[T, H, W, 3]`` uint8 RGB, decoded when sliced (what the
    predictors accept for long videos); each slice reports progress up to ``until``."""

    def __init__(self, context: JobContext, video: Video, until: float) -> None:
        assert video.n_frames is not None and video.height is not None
        assert video.width is not None
        self.context, self.video, self.until = context, video, until
        self.shape = (video.n_frames, video.height, video.width, 3)
        self.read = 0

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, index: slice) -> np.ndarray:
        frames = range(*index.indices(self.shape[0]))
        out = np.stack([read_frame(self.context.media, self.video.id, t, self.video.frame_ext)
                        for t in frames])  # fmt: skip
        self.read += len(frames)
        # The global stage reads each frame about once, with a little temporal context.
        self.context.progress(min(self.until, self.until * self.read / (1.15 * self.shape[0])))
        return out


def _track(
    context: JobContext, video: Video, queries: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, str | None]:
    """Two-stage predictions for ``queries`` ``[N, 3]`` (image pixels) in image pixels, with
    the model's name and TAP-Net's checkpoint hash."""
    assert video.width is not None and video.height is not None
    settings = context.settings
    flow, _ = video_flow(context.media, video)
    with _LOCK:
        model = two_stage(settings.model_checkpoint, settings.model_threads)
        if flow is not None:
            frames = StoredFrames(context, video, until=0.8)
            points, occluded, confidence = model.predict(frames, queries, flow)
        else:
            size = model.tapnet.size
            scale = np.array([size / video.width, size / video.height])
            small = _frames(context, video, size)
            context.progress(0.3, force=True)
            scaled = np.concatenate([queries[:, :1], queries[:, 1:] * scale], axis=1)
            points, occluded, confidence = model.predict(small, scaled)
            points = points / scale
    points[..., 0] = points[..., 0].clip(0, video.width)
    points[..., 1] = points[..., 1].clip(0, video.height)
    return points, occluded, confidence, model.name, model.tapnet.checkpoint_sha256


def run_prelabel(context: JobContext, payload: dict[str, Any]) -> None:
    """Predict every query point of the payload and store one suggestion each, in the
    transaction that marks the job done (so a re-run never stores them twice)."""
    video = _video(context, int(payload["video_id"]))
    queries = payload["queries"]
    context.progress(0.0, force=True)
    txy = np.array([[q["t"], q["x"], q["y"]] for q in queries], dtype=np.float64).reshape(-1, 3)
    points, occluded, confidence, name, sha = _track(context, video, txy)
    context.progress(0.95, force=True)
    with context.db.write() as session:
        for i, q in enumerate(queries):
            session.add(
                Suggestion(
                    video_id=video.id,
                    object_id=q.get("object_id"),
                    job_id=context.job_id,
                    query={"t": q["t"], "x": q["x"], "y": q["y"]},
                    points=[
                        None if o else [float(p[0]), float(p[1])]
                        for p, o in zip(points[i], occluded[i], strict=True)
                    ],
                    occluded=[bool(o) for o in occluded[i]],
                    confidence=[round(float(c), 4) for c in confidence[i]],
                    model=name,
                    checkpoint_sha256=sha,
                    status="open",
                    created_by=payload.get("user_id"),
                )
            )
        context.finish(session)
        session.commit()


def fail_prelabel(context: JobContext, payload: dict[str, Any], error: str) -> None:
    """Nothing to undo: suggestions are stored with ``done``, in one transaction."""


def run_accept(context: JobContext, payload: dict[str, Any]) -> None:
    """Fit the suggestion's keyframes and store its track, ``done`` in the same transaction;
    a suggestion accepted meanwhile (by another job) leaves this one done with nothing more
    stored. The suggestion then names the track (``GET /api/suggestions/{id}``)."""
    suggestion_id = int(payload["suggestion_id"])
    data = AcceptIn.model_validate(payload["body"])
    context.progress(0.0, force=True)
    rounds = 0

    def fitted() -> None:
        nonlocal rounds
        rounds += 1
        context.progress(1 - 0.9**rounds)  # rounds add keyframes until none is needed

    with context.db.read() as session:
        suggestion = session.get(Suggestion, suggestion_id)
        if suggestion is None:
            raise LookupError(f"suggestion {suggestion_id} is gone (its video was deleted)")
        accepted = suggestion.status == "accepted"
        if not accepted:
            prepared, body = prelabels.prepare_accept(
                session,
                media=context.media,
                suggestion_id=suggestion_id,
                data=data,
                progress=fitted,
            )
    with context.db.write() as session:
        if not accepted:
            user = session.get(User, int(payload["user_id"]))
            if user is None:
                raise LookupError(f"user {payload['user_id']}, who accepted it, is gone")
            locked = session.get(Suggestion, suggestion_id, with_for_update=True)
            if locked is not None and locked.status != "accepted":
                prelabels.record_accepted(
                    session, suggestion_id=suggestion_id, prepared=prepared, body=body, user=user
                )
        context.finish(session)
        session.commit()


def fail_accept(context: JobContext, payload: dict[str, Any], error: str) -> None:
    """Nothing to undo: the track is stored with ``done``, in one transaction, and the
    suggestion stays open (it can be accepted again)."""
