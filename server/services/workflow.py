"""Refinement rounds: submit a track, review it (agree or correct), round after round.

A *round* is the editing of a track since the previous round, submitted as one revision,
then one reviewer's verdict on it. Rules:

- A round's review task excludes everyone who edited the track in that round, its last
  editor, and whoever already agreed with that same revision; with nobody else left the
  task waits (the lead's task list says for whom).
- ``agree`` on the submitted revision closes the round; the track is ``accepted`` once the
  project's ``min_review_rounds`` rounds are reviewed, otherwise the same revision goes round
  again to another reviewer.
- ``correct`` saves a new revision through the tracks service and opens the next round, whose
  only editor is that reviewer.
- While a track is ``in_review`` only its reviewer changes it (``PUT`` is a 409).

Each round keeps its diff: keyframes added, deleted and moved against the round's start
revision, and the per-frame displacement of the dense track.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.auth import has_role
from server.db.models import (
    Activity,
    Project,
    ReviewRound,
    Task,
    Track,
    TrackComment,
    TrackRevision,
    User,
    Video,
    utcnow,
)
from server.errors import Conflict, Forbidden, Unprocessable
from server.media import MediaStore
from server.schemas.tracks import TrackUpdate
from server.services import tracks as track_service
from server.services.lookup import get_or_404
from server.services.scores import enqueue_score


def record(
    session: Session, *, user: User, video: Video, stage: str, action: str, task: Task | None = None
) -> None:
    """Note a moment of work for accounting (committed with the caller's transaction)."""
    session.add(
        Activity(
            user_id=user.id,
            project_id=video.project_id,
            video_id=video.id,
            task_id=task.id if task is not None else None,
            stage=stage,
            action=action,
            at=utcnow(),
        )
    )


def check_holder(task: Task, user: User) -> None:
    """409 unless ``user`` holds ``task`` (an expired lease still counts until someone else
    claims the task)."""
    if task.status == "done":
        raise Conflict(f"task {task.id} is done already")
    if task.status != "claimed" or task.assignee_id != user.id:
        raise Conflict(
            f"you do not hold task {task.id}; claim work with GET /api/tasks/next?kind={task.kind}"
        )


def locked_track(session: Session, *, track_id: int) -> Track:
    track = get_or_404(session, Track, track_id, what="track", lock=True)
    track_service.check_live(track)
    return track


# --- submit -------------------------------------------------------------------------------
def submit_track(session: Session, *, track_id: int, user: User) -> Track:
    """Hand a draft track to review: its first (or next) round and a review task."""
    track = locked_track(session, track_id=track_id)
    submit_locked(session, track=track, user=user)
    session.commit()
    return track


def submit_locked(session: Session, *, track: Track, user: User) -> ReviewRound:
    """Submit an already locked draft ``track``; the caller commits."""
    if track.state != "draft":
        raise Conflict(
            f"track {track.id} is {track.state.replace('_', ' ')}; only a draft can be submitted"
        )
    if track.created_by != user.id and not has_role(user.role, "reviewer"):
        raise Forbidden("annotators may submit only their own tracks")
    track_service.check_visible_frame(track)
    previous = last_round(session, track_id=track.id)
    start = 0 if previous is None else previous.result_revision or previous.submitted_revision
    video = session.get(Video, track.video_id)
    assert video is not None
    record(session, user=user, video=video, stage="points", action="submit")
    return open_round(
        session,
        track=track,
        start_revision=start,
        submitted_by=user,
        points_before=previous.points if previous is not None else None,
    )


def last_round(session: Session, *, track_id: int) -> ReviewRound | None:
    return session.scalars(
        select(ReviewRound)
        .where(ReviewRound.track_id == track_id)
        .order_by(ReviewRound.number.desc())
        .limit(1)
    ).first()


def open_round(
    session: Session,
    *,
    track: Track,
    start_revision: int,
    submitted_by: User,
    points_before: list[Any] | None,
    agreed_by: list[int] | None = None,
) -> ReviewRound:
    """A new round for the track's current revision, its diff, its review task and (unless
    that revision has one) a ``score`` job."""
    authors = list(
        session.scalars(
            select(TrackRevision.author_id)
            .where(
                TrackRevision.track_id == track.id,
                TrackRevision.revision > start_revision,
                TrackRevision.revision <= track.revision,
            )
            .order_by(TrackRevision.revision)
        )
    )
    editors = list(dict.fromkeys(a for a in authors if a is not None))
    last_editor = session.scalar(
        select(TrackRevision.author_id).where(
            TrackRevision.track_id == track.id, TrackRevision.revision == track.revision
        )
    )
    excluded = list(
        dict.fromkeys([*editors, *([last_editor] if last_editor else []), *(agreed_by or [])])
    )
    before = session.scalar(
        select(TrackRevision.keyframes).where(
            TrackRevision.track_id == track.id, TrackRevision.revision == start_revision
        )
    )
    number = (
        session.scalar(select(func.max(ReviewRound.number)).where(ReviewRound.track_id == track.id))
        or 0
    ) + 1
    round_ = ReviewRound(
        track_id=track.id,
        number=number,
        start_revision=start_revision,
        submitted_revision=track.revision,
        submitted_by=submitted_by.id,
        editors=editors,
        excluded=excluded,
        points=track.points,
        diff=round_diff(before or [], track.keyframes, points_before, track.points),
    )
    session.add(round_)
    session.flush()
    video = session.get(Video, track.video_id)
    assert video is not None
    session.add(
        Task(
            key=f"review:r{round_.id}",
            project_id=video.project_id,
            video_id=video.id,
            kind="review",
            track_id=track.id,
            object_id=track.object_id,
            round_id=round_.id,
            status="open",
        )
    )
    track.state = "in_review"
    enqueue_score(session, round_=round_, user_id=submitted_by.id)
    return round_


def round_diff(
    before: list[dict[str, Any]],
    after: list[dict[str, Any]],
    points_before: list[Any] | None,
    points_after: list[Any],
) -> dict[str, Any]:
    """Keyframes added, deleted and moved (same frame, new place or kind) from ``before`` to
    ``after``; per-frame displacement of the dense track in pixels (``None`` where either
    revision is occluded; the whole list ``None`` for a track's first round)."""
    old = {kf["t"]: kf for kf in before}
    new = {kf["t"]: kf for kf in after}
    moved = []
    for t in sorted(old.keys() & new.keys()):
        a, b = old[t], new[t]
        distance = math.hypot(b["x"] - a["x"], b["y"] - a["y"])
        if distance > 1e-9 or a["kind"] != b["kind"]:
            moved.append({"t": t, "from": a, "to": b, "distance": distance})
    diff: dict[str, Any] = {
        "added": [new[t] for t in sorted(new.keys() - old.keys())],
        "deleted": [old[t] for t in sorted(old.keys() - new.keys())],
        "moved": moved,
        "displacement": None,
        "max_displacement": None,
        "visibility_changed": [],
    }
    if points_before is not None:
        displacement: list[float | None] = []
        for t, (p, q) in enumerate(zip(points_before, points_after, strict=False)):
            if (p is None) != (q is None):
                diff["visibility_changed"].append(t)
            displacement.append(
                None if p is None or q is None else math.hypot(q[0] - p[0], q[1] - p[1])
            )
        diff["displacement"] = displacement
        diff["max_displacement"] = max((d for d in displacement if d is not None), default=None)
    return diff


# --- review -------------------------------------------------------------------------------
def review_task(session: Session, *, round_id: int) -> Task:
    task = session.scalars(
        select(Task).where(Task.round_id == round_id).with_for_update()
    ).one_or_none()
    assert task is not None, f"round {round_id} has no review task"
    return task


def prepare_correction(
    session: Session,
    *,
    media: MediaStore,
    track_id: int,
    keyframes: list[dict[str, Any]] | None,
    interpolation: str | None,
) -> track_service.PreparedTrack | None:
    """The checked keyframes and dense track of a correction (read session), or None."""
    if keyframes is None:
        return None
    return track_service.prepare_update(
        session,
        media=media,
        track_id=track_id,
        data=TrackUpdate(base_revision=0, keyframes=keyframes, interpolation=interpolation),
    )


def review(
    session: Session,
    *,
    track_id: int,
    user: User,
    verdict: str,
    base_revision: int,
    comment: str | None,
    correction: track_service.PreparedTrack | None,
    interpolation: str | None = None,
) -> Track:
    """Record the verdict of the holder of the track's review task (see the module rules)."""
    track = locked_track(session, track_id=track_id)
    round_ = last_round(session, track_id=track_id)
    if track.state != "in_review" or round_ is None or round_.verdict is not None:
        raise Conflict(f"track {track_id} is not in review (state {track.state})")
    task = review_task(session, round_id=round_.id)
    if task.status != "claimed" or task.assignee_id != user.id:
        raise Conflict(
            f"you do not hold the review task of track {track_id} (task {task.id}); "
            "claim it with GET /api/tasks/next?kind=review"
        )
    if base_revision != track.revision:
        raise Conflict(
            f"track {track_id} is at revision {track.revision}, but this review was based on "
            f"revision {base_revision}; reload it"
        )
    if verdict == "correct" and correction is None:
        raise Unprocessable("a correction needs keyframes")
    if verdict == "agree" and correction is not None:
        raise Unprocessable("agree takes no keyframes; send verdict 'correct' to change the track")
    if verdict == "agree":
        track_service.check_visible_frame(track)
    video = session.get(Video, track.video_id)
    project = session.get(Project, video.project_id) if video is not None else None
    assert video is not None and project is not None
    now = utcnow()
    round_.reviewer_id, round_.verdict, round_.comment, round_.reviewed_at = (
        user.id,
        verdict,
        comment,
        now,
    )
    task.status, task.completed_at, task.lease_expires_at = "done", now, None
    record(session, user=user, video=video, stage="review", action="review", task=task)
    if verdict == "agree":
        round_.result_revision = track.revision
        reviewed = (
            session.scalar(
                select(func.count()).where(
                    ReviewRound.track_id == track_id, ReviewRound.verdict.is_not(None)
                )
            )
            or 0
        )
        if reviewed >= project.min_review_rounds:
            track.state = "accepted"
        else:
            agreed = session.scalars(
                select(ReviewRound.reviewer_id).where(
                    ReviewRound.track_id == track_id,
                    ReviewRound.verdict == "agree",
                    ReviewRound.submitted_revision == track.revision,
                )
            )
            open_round(
                session,
                track=track,
                start_revision=track.revision,
                submitted_by=user,
                points_before=round_.points,
                agreed_by=[a for a in agreed if a is not None],
            )
    else:
        assert correction is not None
        data = TrackUpdate(
            base_revision=base_revision,
            keyframes=[kf.as_dict() for kf in correction.keyframes],
            interpolation=interpolation,
        )
        track_service.update_track(
            session, track_id=track_id, data=data, prepared=correction, user=user, reviewing=True
        )
        round_.result_revision = track.revision
        open_round(
            session,
            track=track,
            start_revision=round_.submitted_revision,
            submitted_by=user,
            points_before=round_.points,
        )
    session.commit()
    return track


def list_rounds(session: Session, *, track_id: int) -> list[ReviewRound]:
    track_service.get_track(session, track_id=track_id)
    return list(
        session.scalars(
            select(ReviewRound).where(ReviewRound.track_id == track_id).order_by(ReviewRound.number)
        )
    )


# --- comments -----------------------------------------------------------------------------
def add_comment(session: Session, *, track_id: int, t: int, text: str, user: User) -> TrackComment:
    track = track_service.get_track(session, track_id=track_id)
    video = session.get(Video, track.video_id)
    assert video is not None and video.n_frames is not None
    if not 0 <= t < video.n_frames:
        raise Unprocessable(f"frame {t} is outside the video (0..{video.n_frames - 1})")
    comment = TrackComment(track_id=track_id, t=t, text=text, author_id=user.id)
    session.add(comment)
    session.commit()
    return comment


def list_comments(session: Session, *, track_id: int) -> list[TrackComment]:
    track_service.get_track(session, track_id=track_id)
    return list(
        session.scalars(
            select(TrackComment)
            .where(TrackComment.track_id == track_id)
            .order_by(TrackComment.t, TrackComment.id)
        )
    )
