"""Scoring submitted tracks for the reviewers, and ordering reviews by the score.

Every round opened for review (``services.workflow.open_round``: a submit, a correction, a
further round) queues a ``score`` job for the revision under review, unless that revision
has a score already or a job on its way to one. The job (``server.jobs.score_jobs``) asks
the video's stored flow and frames what they say against the track, frame by frame
(``server.evidence``: the annotation against the forward-backward-consistent flow from its
other frames; visibility against where the flow carries the point on consistently while it
looks the same), turns that into a suspicion per frame and a score per track
(:func:`score_revision`, :func:`score_track`). ``GET /api/tracks/{id}/score`` serves the
result. ``benchmarks/score_eval.py`` measures how well it finds injected mistakes.

A project whose ``review_order`` is ``model_score`` hands out its review tasks most
suspicious first (:func:`order_reviews`, used by ``services.tasks.claim_next``); tasks not
scored yet follow, in submit order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from opticalflow.engines import DEFAULT_ENGINE, get_engine
from opticalflow.fields import ArrayFlow, VideoFlow
from server.db.models import Job, Project, ReviewRound, Task, Track, TrackScore
from server.errors import NotFound
from server.evidence import SIZE, WINDOW, Evidence, frame_evidence
from server.jobs.outbox import enqueue
from server.services.lookup import get_or_404

MODEL = "evidence:flow"  # the provenance of a score (TrackScore.model)
OFFSET_PX = 8.0  # px at 256x256 off the flow's consensus: fully suspicious (TAP-Vid's 8 px)
SEEN_FRAMES = 3.0  # frames the flow carries a point marked hidden on, looking the same: 1
WORST = 3  # the track's score is the mean suspicion of its this many worst frames
SUSPICIOUS_AT = 0.25  # frames at least this suspicious are listed
MAX_SUSPICIOUS_FRAMES = 10
APART = 3  # listed frames lie more than this many frames apart: one frame per problem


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


def score_revision(
    frames: np.ndarray, flow: VideoFlow | None, annotated: list[Any], size: tuple[int, int]
) -> dict[str, Any]:
    """The :class:`TrackScore` fields (but the ids and the checkpoint) of a dense track
    (per frame ``[x, y]`` or ``None``) of a video of ``size`` ``(width, height)``: its
    evidence (``server.evidence``) on the video's ``frames`` (``[T, 256, 256]`` grey, the
    video resized) and its stored ``flow`` at ``size``. Without that flow (not computed
    yet, or switched off) the flow of the frames the track's chains cross is computed here
    at 256x256 (:func:`local_flow`), and ``model`` says so."""
    occluded = np.array([p is None for p in annotated], bool)
    points = np.array([p if p is not None else (np.nan, np.nan) for p in annotated], float)
    points = points.reshape(-1, 2)
    if flow is not None:
        return {**score_track(frame_evidence(flow, frames, points, occluded, size)), "model": MODEL}
    scale = np.array([SIZE / size[0], SIZE / size[1]])
    found = frame_evidence(
        local_flow(frames, occluded), frames, points * scale, occluded, (SIZE, SIZE)
    )
    found = replace(found, points=found.points / scale, chained=found.chained / scale)
    return {**score_track(found), "model": f"{MODEL}@{SIZE}"}


def local_flow(frames: np.ndarray, occluded: np.ndarray) -> ArrayFlow:
    """DIS flow (``opticalflow.engines``' default engine) both ways between the consecutive
    ``frames`` that chains of a track with this ``occluded`` cross: from :data:`WINDOW`
    frames before its first visible frame to as many after its last; zero elsewhere,
    where no chain reads it."""
    n = len(frames)
    forward = np.zeros((max(n - 1, 0), *frames.shape[1:3], 2), np.float32)
    backward = np.zeros_like(forward)
    visible = np.flatnonzero(~occluded)
    if len(visible) == 0 or n < 2:
        return ArrayFlow(forward, backward)
    engine = get_engine(DEFAULT_ENGINE)
    prepared = {}
    for i in range(max(0, visible[0] - WINDOW), min(n - 1, visible[-1] + WINDOW)):
        a = prepared.pop(i, None)
        a = engine.prepare(frames[i]) if a is None else a
        b = prepared[i + 1] = engine.prepare(frames[i + 1])
        forward[i] = engine.compute_prepared(a, b)
        backward[i] = engine.compute_prepared(b, a)
    return ArrayFlow(forward, backward)


def suspicion(evidence: Evidence) -> np.ndarray:
    """Per frame in [0, 1], how suspicious the annotation is there (NaN where nothing
    speaks for or against it): the larger of ``offset / OFFSET_PX`` and ``seen /
    SEEN_FRAMES``."""
    stacked = np.stack([evidence.offset / OFFSET_PX, evidence.seen / SEEN_FRAMES])
    known = np.isfinite(stacked).any(axis=0)
    value = np.nanmax(np.where(np.isfinite(stacked), stacked, -np.inf), axis=0)
    return np.where(known, np.clip(value, 0.0, 1.0), np.nan)


def score_track(evidence: Evidence) -> dict[str, Any]:
    """The score of a track from its :class:`Evidence`: ``score`` the mean of its
    :data:`WORST` highest frame suspicions (0 when no frame has any), ``suspicious_frames``
    those of at least :data:`SUSPICIOUS_AT`, most suspicious first, each more than
    :data:`APART` frames from every frame listed before it, so that one problem is listed
    once (at most :data:`MAX_SUSPICIOUS_FRAMES`), ``per_frame_distance`` how far (image pixels) the
    annotation is from where the flow puts the point, ``occlusion_disagreement`` the
    occluded frames where the point looks seen."""
    value = suspicion(evidence)
    known = np.flatnonzero(np.isfinite(value))
    ranked = known[np.argsort(-value[known], kind="stable")]
    score = float(np.mean(value[ranked[:WORST]])) if len(ranked) else 0.0
    chained = evidence.chained
    distance = [
        None if np.isnan(c).any() or np.isnan(p).any() else round(float(np.hypot(*(p - c))), 3)
        for p, c in zip(evidence.points, chained, strict=True)
    ]
    picked: list[int] = []
    for t in ranked:
        if value[t] < SUSPICIOUS_AT or len(picked) == MAX_SUSPICIOUS_FRAMES:
            break
        if all(abs(int(t) - u) > APART for u in picked):
            picked.append(int(t))
    return {
        "score": score,
        "suspicious_frames": picked,
        "per_frame_distance": distance,
        "occlusion_disagreement": [int(t) for t in np.flatnonzero(evidence.seen > 0)],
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
