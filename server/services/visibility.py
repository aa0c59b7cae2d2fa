"""Who sees what under blind double annotation (``services.double``): the checks every
track, video and project route goes through (``server.api.deps``: ``VisibleTrack``,
``EditableTrack``, ``VideoViewer``, ...).

- While their ``double`` task is not done, the second annotator sees none of the video's
  other tracks (``blind_videos``, ``hidden_tracks``), may create none there
  (``check_may_create``) and sees no export or statistics of its project
  (``check_sees_project``).
- Nobody but the second annotator and leads ever sees the second tracks; they change only by
  their annotator, before the task is done (``check_visible``, ``check_editable``).
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.auth import has_role
from server.db.models import DoubleAnnotation, DoubleTrack, Task, Track, User, Video
from server.errors import Conflict, Forbidden


# --- the video's mark and its second tracks -------------------------------------------------
def for_video(session: Session, video_id: int) -> DoubleAnnotation | None:
    return session.scalars(
        select(DoubleAnnotation).where(DoubleAnnotation.video_id == video_id)
    ).one_or_none()


def second_tracks(session: Session, double: DoubleAnnotation) -> list[DoubleTrack]:
    return list(
        session.scalars(
            select(DoubleTrack)
            .where(DoubleTrack.double_id == double.id)
            .order_by(DoubleTrack.query_index)
        )
    )


# --- who sees what ------------------------------------------------------------------------
def blind_videos(session: Session, *, user: User) -> set[int]:
    """Videos whose other tracks ``user`` may not see now (their double task is not done;
    a lead who took a double task is as blind as anyone else)."""
    return set(
        session.scalars(
            select(DoubleAnnotation.video_id)
            .join(Task, Task.id == DoubleAnnotation.task_id)
            .where(DoubleAnnotation.second_annotator_id == user.id, Task.status != "done")
        )
    )


def hidden_tracks(session: Session, *, user: User, video_id: int) -> set[int]:
    """Ids of the tracks of ``video_id`` that ``user`` may not see."""
    double = for_video(session, video_id)
    if double is None:
        return set()
    seconds = {d.second_track_id for d in second_tracks(session, double)}
    if double.second_annotator_id == user.id:
        if video_id not in blind_videos(session, user=user):
            return set()
        others = session.scalars(select(Track.id).where(Track.video_id == video_id))
        return {t for t in others if t not in seconds}
    return set() if has_role(user.role, "lead") else seconds


def check_visible(session: Session, *, user: User, track_id: int, editing: bool = False) -> None:
    """403 when ``user`` may not see the track (see the module rules), and with ``editing``
    409 when it is a second annotation they may not change (:func:`check_editable`); unknown
    ids pass (the caller answers 404). One query when the video has no double annotation,
    as nearly every video has not: this runs on every track request."""
    row = session.execute(
        select(Track.video_id, DoubleAnnotation.id, DoubleAnnotation.second_annotator_id)
        .outerjoin(DoubleAnnotation, DoubleAnnotation.video_id == Track.video_id)
        .where(Track.id == track_id)
    ).first()
    if row is None or row[1] is None:
        return
    video_id, _, annotator = row
    if track_id not in hidden_tracks(session, user=user, video_id=video_id):
        if editing:
            check_editable(session, user=user, track_id=track_id)
        return
    # ``hidden_tracks`` hides anything from the second annotator only while the video is in
    # their ``blind_videos``: it has answered that already.
    if annotator == user.id:
        raise Forbidden(
            f"track {track_id} is hidden from you while you annotate video {video_id} "
            "independently (double annotation); complete that task first"
        )
    raise Forbidden(f"track {track_id} is an independent second annotation, shown to leads only")


def check_may_create(session: Session, *, user: User, video_id: int) -> None:
    if video_id in blind_videos(session, user=user):
        raise Conflict(
            f"you are annotating video {video_id} independently: its tracks are the query "
            "tracks of your double-annotation task"
        )


def check_editable(session: Session, *, user: User, track_id: int) -> None:
    """A second annotation's track changes only by its annotator while the double task is
    not done: once they have seen the first round (or anyone else has), editing it would
    bend the agreement report towards it."""
    row = session.execute(
        select(DoubleAnnotation.second_annotator_id, Task.status)
        .join(DoubleTrack, DoubleTrack.double_id == DoubleAnnotation.id)
        .join(Task, Task.id == DoubleAnnotation.task_id)
        .where(DoubleTrack.second_track_id == track_id)
    ).first()
    if row is None:
        return
    annotator, status = row
    if annotator != user.id or status == "done":
        raise Conflict(
            f"track {track_id} is an independent second annotation: it changes only by its "
            "annotator, before the double-annotation task is completed"
        )


def check_sees_project(session: Session, *, user: User, project_id: int) -> None:
    """409 while ``user`` annotates a video of the project blind: exports and statistics
    would show them its first round (a lead who takes a double task is blind too)."""
    blind = blind_videos(session, user=user)
    if not blind:
        return
    video = session.scalar(
        select(Video.id).where(Video.id.in_(blind), Video.project_id == project_id).limit(1)
    )
    if video is not None:
        raise Conflict(
            f"you are annotating video {video} of this project independently (double "
            "annotation): exports and statistics would show you its first round; complete "
            "that task first"
        )


def is_second_track(session: Session, track_id: int) -> bool:
    return (
        session.scalar(select(DoubleTrack.id).where(DoubleTrack.second_track_id == track_id))
        is not None
    )
