"""Stage-1 objects: a label and a box every ``box_interval`` frames, edited with revisions.

Deleting an object deletes its tracks with it, at the same moment, and keeps all of them:
restoring the object brings back exactly the tracks deleted with it.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.auth import has_role
from server.db.models import Project, Track, User, VideoObject, utcnow
from server.errors import Conflict, Forbidden, NotFound, Unprocessable
from server.schemas.objects import Box, ObjectCreate, ObjectUpdate
from server.services.lookup import get_or_404
from server.services.tracks import check_may_delete, check_may_restore
from server.services.videos import ready_video


def _checked_boxes(
    boxes: dict[int, Box], n_frames: int, width: int, height: int
) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for t, (x0, y0, x1, y1) in sorted(boxes.items()):
        if not 0 <= t < n_frames:
            raise Unprocessable(f"box at frame {t} is outside the video (0..{n_frames - 1})")
        if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
            raise Unprocessable(
                f"box at frame {t} must satisfy 0 <= x0 < x1 <= {width} "
                f"and 0 <= y0 < y1 <= {height}"
            )
        out[str(t)] = [float(x0), float(y0), float(x1), float(y1)]
    return out


def create_object(
    session: Session, *, video_id: int, data: ObjectCreate, user: User
) -> VideoObject:
    video = ready_video(session, video_id=video_id, lock="change")  # an exact count
    project = session.get(Project, video.project_id)
    assert project is not None and video.n_frames and video.width and video.height
    count = (
        session.scalar(
            select(func.count()).where(
                VideoObject.video_id == video_id, VideoObject.deleted_at.is_(None)
            )
        )
        or 0
    )
    if count >= project.max_objects:
        raise Conflict(
            f"video {video_id} already has the project's maximum of {project.max_objects} objects"
        )
    obj = VideoObject(
        video_id=video_id,
        label=data.label,
        boxes=_checked_boxes(data.boxes, video.n_frames, video.width, video.height),
        created_by=user.id,
    )
    session.add(obj)
    session.commit()
    return obj


def list_objects(session: Session, *, video_id: int, deleted: bool = False) -> list[VideoObject]:
    """The video's objects, or (``deleted``) the ones deleted and not restored."""
    ready_video(session, video_id=video_id)
    gone = VideoObject.deleted_at.is_not(None) if deleted else VideoObject.deleted_at.is_(None)
    return list(
        session.scalars(
            select(VideoObject)
            .where(VideoObject.video_id == video_id, gone)
            .order_by(VideoObject.id)
        )
    )


def _locked(session: Session, object_id: int) -> VideoObject:
    return get_or_404(session, VideoObject, object_id, what="object", lock=True)


def _check_live(obj: VideoObject) -> None:
    if obj.deleted_at is not None:
        raise NotFound(
            f"object {obj.id} was deleted; a lead (or whoever deleted it) can restore it "
            f"with POST /api/objects/{obj.id}/restore"
        )


def delete_object(session: Session, *, object_id: int, user: User) -> VideoObject:
    """Delete an object and its tracks (its author, or a lead; a lead when one of its tracks
    is in review or accepted). All of it stays restorable."""
    obj = _locked(session, object_id)
    _check_live(obj)
    if obj.created_by != user.id and not has_role(user.role, "lead"):
        raise Forbidden(f"only its author or a lead may delete object {object_id}")
    tracks = list(
        session.scalars(
            select(Track)
            .where(Track.object_id == object_id, Track.deleted_at.is_(None))
            .with_for_update()
        )
    )
    for track in tracks:
        if track.created_by != user.id and track.state == "draft":
            continue  # someone else's draft goes with the object they drew it on
        check_may_delete(track, user)
    now = utcnow()
    obj.deleted_at, obj.deleted_by = now, user.id
    for track in tracks:
        track.deleted_at, track.deleted_by = now, user.id
    session.commit()
    return obj


def restore_object(session: Session, *, object_id: int, user: User) -> VideoObject:
    """Bring back a deleted object with the tracks deleted with it."""
    obj = _locked(session, object_id)
    if obj.deleted_at is None:
        raise Conflict(f"object {object_id} is not deleted")
    check_may_restore(obj.deleted_by, user, f"object {object_id}")
    for track in session.scalars(
        select(Track)
        .where(Track.object_id == object_id, Track.deleted_at == obj.deleted_at)
        .with_for_update()
    ):
        track.deleted_at, track.deleted_by = None, None
    obj.deleted_at, obj.deleted_by = None, None
    session.commit()
    return obj


def update_object(
    session: Session, *, object_id: int, data: ObjectUpdate, user: User
) -> VideoObject:
    """Change label or boxes if ``data.base_revision`` is current (row locked); 409 otherwise."""
    obj = _locked(session, object_id)
    _check_live(obj)
    video = ready_video(session, video_id=obj.video_id)
    assert video.n_frames and video.width and video.height
    if obj.revision != data.base_revision:
        raise Conflict(
            f"object {object_id} is at revision {obj.revision}, but this edit was based on "
            f"revision {data.base_revision}; reload it and apply your change again"
        )
    if data.label is not None:
        obj.label = data.label
    if data.boxes is not None:
        obj.boxes = _checked_boxes(data.boxes, video.n_frames, video.width, video.height)
    obj.revision += 1
    obj.updated_at = utcnow()
    session.commit()
    return obj
