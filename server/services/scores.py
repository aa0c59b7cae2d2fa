"""Scoring submitted tracks with TAP-Net, and ordering reviews by the score.

Every round opened for review (``services.workflow.open_round``: a submit, a correction, a
further round) queues a ``score`` job for the revision under review, unless that revision
has a score already or a job on its way to one. The job (``server.jobs.model_jobs``)
predicts the point from the track's own first visible position and compares, frame by
frame, with the track's dense points (:func:`score_track`). ``GET /api/tracks/{id}/score``
serves the result.

A project whose ``review_order`` is ``model_score`` hands out its review tasks most
suspicious first (:func:`order_reviews`, used by ``services.tasks.claim_next``); tasks not
scored yet follow, in submit order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import Job, Project, ReviewRound, Task, Track, TrackScore
from server.errors import NotFound
from server.jobs.outbox import enqueue
from server.services.lookup import get_or_404

DISTANCE_PX_AT_256 = 8.0  # a frame is fully suspicious this far off (TAP-Vid's 8 px at 256)
SUSPICIOUS_AT = 0.5  # frames at least this suspicious are listed
MAX_SUSPICIOUS_FRAMES = 10


def enqueue_score(session: Session, *, round_: ReviewRound, user_id: int | None) -> None:
    """Queue the scoring of the round's submitted revision (the caller commits)."""
    track_id, revision = round_.track_id, round_.submitted_revision
    scored = session.scalar(
        select(TrackScore.id).where(
            TrackScore.track_id == track_id, TrackScore.revision == revision
        )
    )
    pending = session.scalars(
        select(Job.payload).where(Job.kind == "score", Job.status.in_(("queued", "running")))
    )
    if scored is None and not any(
        (p["track_id"], p["revision"]) == (track_id, revision) for p in pending
    ):
        enqueue(
            session,
            "score",
            {
                "track_id": track_id,
                "revision": revision,
                "round_id": round_.id,
                "user_id": user_id,
            },
        )


def score_track(
    annotated: list[Any],
    predicted: np.ndarray,
    predicted_occluded: np.ndarray,
    width: int,
    height: int,
) -> dict[str, Any]:
    """Compare a dense track (per frame ``[x, y]`` or ``None``) with the model's prediction
    (``[T, 2]`` image pixels, ``[T]`` occluded).

    Per frame: the distance in image pixels where both see the point; a suspicion of
    ``min(1, d / 8 px)`` with ``d`` measured at 256x256, or 1 where exactly one side says
    occluded, 0 where both do. ``score`` is the mean suspicion over frames where either
    side sees the point (0 when neither ever does).
    """
    scale = np.array([256.0 / width, 256.0 / height])
    distance: list[float | None] = []
    suspicion = []
    disagree = []
    for t, p in enumerate(annotated):
        model_sees = not bool(predicted_occluded[t])
        if p is None and not model_sees:
            distance.append(None)
            suspicion.append(None)
            continue
        if (p is None) != (not model_sees):
            distance.append(None)
            suspicion.append(1.0)
            disagree.append(t)
            continue
        offset = np.asarray(p, dtype=float) - predicted[t]
        distance.append(float(math.hypot(*offset)))
        suspicion.append(min(1.0, float(np.linalg.norm(offset * scale)) / DISTANCE_PX_AT_256))
    counted = [(s, t) for t, s in enumerate(suspicion) if s is not None]
    score = float(np.mean([s for s, _ in counted])) if counted else 0.0
    worst = sorted((t for s, t in counted if s >= SUSPICIOUS_AT), key=lambda t: -suspicion[t])
    return {
        "score": score,
        "suspicious_frames": worst[:MAX_SUSPICIOUS_FRAMES],
        "per_frame_distance": distance,
        "occlusion_disagreement": disagree,
    }


def get_score(session: Session, *, track_id: int, revision: int | None) -> TrackScore:
    """The score of ``revision`` of the track (default its current revision); 404 when the
    track or its score does not exist yet."""
    track = get_or_404(session, Track, track_id, what="track")
    wanted = track.revision if revision is None else revision
    score = session.scalars(
        select(TrackScore).where(TrackScore.track_id == track_id, TrackScore.revision == wanted)
    ).first()
    if score is None:
        raise NotFound(
            f"revision {wanted} of track {track_id} is not scored yet (a score job runs when "
            "a revision is submitted for review)"
        )
    return score


def order_reviews(session: Session, candidates: Sequence[Any]) -> list[Any]:
    """Review-task rows (``Task.id`` first) in claim order: tasks of ``model_score``
    projects with a score, highest first; then everything else as given (submit order)."""
    ids = [row[0] for row in candidates]
    if not ids:
        return list(candidates)
    scored = dict(
        session.execute(
            select(Task.id, TrackScore.score)
            .join(Project, Project.id == Task.project_id)
            .join(ReviewRound, ReviewRound.id == Task.round_id)
            .join(
                TrackScore,
                (TrackScore.track_id == ReviewRound.track_id)
                & (TrackScore.revision == ReviewRound.submitted_revision),
            )
            .where(Task.id.in_(ids), Project.review_order == "model_score")
        ).all()
    )
    return sorted(candidates, key=lambda row: (0, -scored[row[0]]) if row[0] in scored else (1, 0))
