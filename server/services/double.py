"""Independent double annotation and the inter-rater agreement report (issue 6, item 4).

- A lead marks a video (``mark``): its first-round tracks give one query point each (the
  track's first ``ENTER`` keyframe: ``t, x, y``), and a ``double`` task joins the queue.
- The task goes to someone who never edited nor reviewed a first-round track
  (``excluded``). When it is claimed, ``start`` makes that annotator one track per query,
  starting with an ``ENTER`` at the query point (if someone else held the task before and
  let it go, their tracks are replaced: the two annotations stay independent).
- Until the task is done, the second annotator sees none of the video's other tracks, and
  nobody but the second annotator and leads ever sees the second tracks (the policy is
  ``services.visibility``: the API answers 403 or leaves them out of lists). Second tracks are
  for comparison only: they are never submitted to review.
- A lead may undo a mark (``unmark``): the ``double`` task, the mark and the second tracks
  go in one transaction, and the video may be marked again. Work on the second tracks (see
  ``unmark``) or a completed task is a 409 unless the lead passes ``discard``; an annotator
  who held the task then gets 404 on it and on its tracks.
- ``report``: per video, the agreement of the second annotation with the first
  (``model.tapvid.agreement``: occlusion accuracy and ``<delta^x`` at 1, 2, 4, 8, 16 px at
  256x256, the first round as ground truth), and the mean over videos (as the TAP-Vid
  evaluation pools videos).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sqlalchemy import delete, func, or_, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from model.tapvid.agreement import AGREEMENT_KEYS, agreement
from model.tapvid.metrics import average_over_videos
from server.db.models import (
    DoubleAnnotation,
    DoubleTrack,
    ReviewRound,
    Task,
    Track,
    TrackComment,
    TrackRevision,
    User,
    Video,
)
from server.errors import Conflict, NotFound
from server.media import MediaStore
from server.services import tracks as track_service
from server.services.projects import get_project
from server.services.videos import get_video, ready_video
from server.services.visibility import for_video, second_tracks


# --- marking ------------------------------------------------------------------------------
def first_enter(keyframes: list[dict[str, Any]]) -> dict[str, Any] | None:
    enters = [kf for kf in keyframes if kf["kind"] == "ENTER"]
    return min(enters, key=lambda kf: kf["t"]) if enters else None


def mark(session: Session, *, video_id: int, user: User) -> DoubleAnnotation:
    """Mark a video for double annotation: fix its query points and queue a ``double`` task."""
    video = ready_video(session, video_id=video_id)
    if for_video(session, video_id) is not None:
        raise Conflict(f"video {video_id} is marked for double annotation already")
    queries = []
    for track in session.scalars(
        select(Track)
        .where(Track.video_id == video_id, Track.deleted_at.is_(None))
        .order_by(Track.id)
    ):
        enter = first_enter(track.keyframes)
        if enter is not None:
            queries.append(
                {"track_id": track.id, "t": enter["t"], "x": enter["x"], "y": enter["y"]}
            )
    if not queries:
        raise Conflict(
            f"video {video_id} has no track with an ENTER keyframe yet: the first round gives "
            "the query points, so annotate it first"
        )
    task = Task(
        key=f"double:v{video_id}",
        project_id=video.project_id,
        video_id=video_id,
        kind="double",
        status="open",
    )
    session.add(task)
    try:
        session.flush()
    except IntegrityError:  # another lead marked it at the same moment (PostgreSQL)
        session.rollback()
        raise Conflict(f"video {video_id} is marked for double annotation already") from None
    double = DoubleAnnotation(
        project_id=video.project_id,
        video_id=video_id,
        task_id=task.id,
        queries=queries,
        created_by=user.id,
    )
    session.add(double)
    session.commit()
    return double


def unmark(session: Session, *, video_id: int, discard: bool = False) -> None:
    """Undo :func:`mark`: delete the video's ``double`` task, its mark and its second tracks
    in one transaction (so it may be marked again).

    *Work done* is a second track (of whoever holds or held the task) with a saved revision
    above 1 (``start`` writes revision 1, the bare query point) or with a comment. With work
    done, or once the task is done (the video would leave the agreement report), this is a
    409 that says how many tracks and whose, unless ``discard``. The video (as
    ``videos.delete_video`` locks it first), the mark, the task and the second tracks are
    locked in that order, so a save, a claim or a completion running at the same time either
    lands first (and is counted here) or finds them gone (404)."""
    get_video(session, video_id=video_id, lock="keep")
    double = session.scalars(
        select(DoubleAnnotation)
        .where(DoubleAnnotation.video_id == video_id)
        .with_for_update()
        .execution_options(populate_existing=True)
    ).one_or_none()
    if double is None:
        raise NotFound(f"video {video_id} is not marked for double annotation")
    task = session.scalars(
        select(Task)
        .where(Task.id == double.task_id)
        .with_for_update()
        .execution_options(populate_existing=True)
    ).one_or_none()
    seconds = list(
        session.scalars(
            select(Track.id)
            .join(DoubleTrack, DoubleTrack.second_track_id == Track.id)
            .where(DoubleTrack.double_id == double.id)
            .with_for_update()
        )
    )
    if not discard:
        if task is not None and task.status == "done":
            raise Conflict(
                f"the double annotation of video {video_id} is complete"
                f"{_by(session, {double.second_annotator_id})}: unmarking deletes its "
                f"{_second_tracks(len(seconds))} and removes the video from the agreement "
                "report; pass discard=true to do so"
            )
        edited = select(TrackRevision.track_id, TrackRevision.author_id).where(
            TrackRevision.track_id.in_(seconds), TrackRevision.revision > 1
        )
        commented = select(TrackComment.track_id, TrackComment.author_id).where(
            TrackComment.track_id.in_(seconds)
        )
        work = session.execute(edited.union(commented)).all()
        if work:
            worked = len({track_id for track_id, _ in work})
            raise Conflict(
                f"{_second_tracks(worked)} of video {video_id} "
                f"{'hold' if worked > 1 else 'holds'} work"
                f"{_by(session, {author for _, author in work})} (saved edits or comments); "
                "pass discard=true to delete them with the mark"
            )
    # Revisions, comments and the double_tracks rows go with their tracks (ON DELETE CASCADE).
    session.execute(delete(Track).where(Track.id.in_(seconds)))
    session.execute(delete(DoubleAnnotation).where(DoubleAnnotation.id == double.id))
    if task is not None:
        session.execute(delete(Task).where(Task.id == task.id))
    session.commit()


def _second_tracks(n: int) -> str:
    return f"{n} second track{'' if n == 1 else 's'}"


def _by(session: Session, user_ids: set[int | None]) -> str:
    names = sorted(session.scalars(select(User.username).where(User.id.in_(user_ids - {None}))))
    return f" by {', '.join(names)}" if names else ""


def excluded(session: Session, double: DoubleAnnotation) -> set[int]:
    """Who may not do the second annotation: everyone who created, edited or reviewed a
    first-round track."""
    first = [q["track_id"] for q in double.queries]
    people = set(session.scalars(select(Track.created_by).where(Track.id.in_(first))))
    people |= set(
        session.scalars(select(TrackRevision.author_id).where(TrackRevision.track_id.in_(first)))
    )
    people |= set(
        session.scalars(select(ReviewRound.reviewer_id).where(ReviewRound.track_id.in_(first)))
    )
    return {p for p in people if p is not None}


def may_take(session: Session, *, video_id: int, user: User) -> bool:
    """Whether ``user`` may hold the ``double`` task of ``video_id`` (never touched its first
    round)."""
    double = for_video(session, video_id)
    return double is None or user.id not in excluded(session, double)


def check_may_take(session: Session, *, task: Task, user: User) -> None:
    """409 unless ``user`` may hold this ``double`` task."""
    if not may_take(session, video_id=task.video_id, user=user):
        raise Conflict(
            f"{user.username} worked on the first round of video {task.video_id}; the double "
            "annotation needs someone who has not seen it"
        )


# --- the second annotator's tracks -----------------------------------------------------------
def start(session: Session, *, media: MediaStore, task: Task, user: User) -> None:
    """Give the holder of a ``double`` task their tracks, one per query (idempotent; the
    row lock keeps two parallel calls from making them twice)."""
    double = session.scalars(
        select(DoubleAnnotation)
        .where(DoubleAnnotation.video_id == task.video_id)
        .with_for_update()
        .execution_options(populate_existing=True)
    ).one_or_none()
    if double is None:  # a lead unmarked the video between the claim and now
        raise NotFound(f"video {task.video_id} is no longer marked for double annotation")
    if double.second_annotator_id == user.id and second_tracks(session, double):
        return
    old = [d.second_track_id for d in second_tracks(session, double)]
    session.execute(delete(DoubleTrack).where(DoubleTrack.double_id == double.id))
    if old:
        session.execute(delete(TrackRevision).where(TrackRevision.track_id.in_(old)))
        session.execute(delete(Track).where(Track.id.in_(old)))
    for i, query in enumerate(double.queries):
        enter = {"t": query["t"], "x": query["x"], "y": query["y"], "kind": "ENTER"}
        prepared = track_service.prepare(
            session, media=media, video_id=task.video_id, keyframes=[enter], interpolation="assist"
        )
        track = Track(
            video_id=task.video_id,
            revision=1,
            tag=f"query {i + 1}",
            created_by=user.id,
            updated_by=user.id,
            **prepared.columns(),
        )
        session.add(track)
        session.flush()
        session.add(track_service.revision_of(track, user))
        session.add(
            DoubleTrack(
                double_id=double.id,
                query_index=i,
                first_track_id=query["track_id"],
                second_track_id=track.id,
            )
        )
    double.second_annotator_id = user.id
    session.commit()


def check_complete(session: Session, *, task: Task, user: User) -> None:
    double = for_video(session, task.video_id)
    if (
        double is None
        or double.second_annotator_id != user.id
        or not second_tracks(session, double)
    ):
        raise Conflict(
            f"task {task.id} has no tracks of yours yet: claim it with "
            "GET /api/tasks/next?kind=double"
        )


# --- the report ---------------------------------------------------------------------------
def _arrays(tracks: list[Track], n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    points = np.full((len(tracks), n_frames, 2), np.nan)
    occluded = np.ones((len(tracks), n_frames), dtype=bool)
    for i, track in enumerate(tracks):
        for t, (p, occ) in enumerate(zip(track.points, track.occluded, strict=False)):
            if p is not None and not occ:
                points[i, t] = p
                occluded[i, t] = False
    return points, occluded


def _json(metrics: dict[str, float]) -> dict[str, float | None]:
    return {k: (None if math.isnan(v) else round(v, 6)) for k, v in metrics.items()}


def report(session: Session, *, project_id: int) -> dict[str, Any]:
    """Agreement per marked video (metrics once its double task is done) and pooled."""
    get_project(session, project_id=project_id)
    users = {u.id: u.username for u in session.scalars(select(User))}
    doubles = list(
        session.scalars(
            select(DoubleAnnotation)
            .where(DoubleAnnotation.project_id == project_id)
            .order_by(DoubleAnnotation.video_id)
        )
    )
    rows, finished = [], []
    for double in doubles:
        video = session.get(Video, double.video_id)
        task = session.get(Task, double.task_id) if double.task_id else None
        assert video is not None and video.n_frames and video.width and video.height
        pairs = second_tracks(session, double)
        status = (
            "done"
            if task is not None and task.status == "done"
            else "annotating"
            if double.second_annotator_id is not None and pairs
            else "waiting"
        )
        row: dict[str, Any] = {
            "video_id": video.id,
            "name": video.name,
            "status": status,
            "task_id": double.task_id,
            "queries": len(double.queries),
            "first_round_accepted": session.scalar(
                select(func.count()).where(
                    Track.id.in_([q["track_id"] for q in double.queries]),
                    Track.state == "accepted",
                )
            ),
            "first_annotators": sorted(users.get(u, "?") for u in excluded(session, double)),
            "second_annotator": users.get(double.second_annotator_id or 0),
            "metrics": None,
        }
        if status == "done":
            by_id = {
                t.id: t
                for t in session.scalars(
                    select(Track).where(
                        or_(
                            Track.id.in_([p.first_track_id for p in pairs]),
                            Track.id.in_([p.second_track_id for p in pairs]),
                        )
                    )
                )
            }
            first = [by_id[p.first_track_id] for p in pairs]
            second = [by_id[p.second_track_id] for p in pairs]
            pa, oa = _arrays(first, video.n_frames)
            pb, ob = _arrays(second, video.n_frames)
            metrics = agreement(pa, oa, pb, ob, video.width, video.height)
            row["metrics"] = _json(metrics)
            if not any(math.isnan(v) for v in metrics.values()):
                finished.append(metrics)
        rows.append(row)
    pooled = (
        _json(average_over_videos({k: np.float64(v) for k, v in m.items()} for m in finished))
        if finished
        else None
    )
    return {
        "project_id": project_id,
        "metric_keys": list(AGREEMENT_KEYS),
        "note": (
            "the first round (its current revisions: see first_round_accepted) is the ground "
            "truth; frames after each query's first visible frame, at 256x256; pooled is the "
            "mean over videos with something to compare"
        ),
        "videos": rows,
        "pooled": pooled,
        "pooled_videos": len(finished),
    }
