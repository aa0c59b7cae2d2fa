"""Stage-1 objects: a label and a box every ``box_interval`` frames, edited with revisions."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.db.models import Project, User, VideoObject, utcnow
from server.errors import Conflict, NotFound, Unprocessable
from server.schemas import Box, ObjectCreate, ObjectUpdate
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
    count = session.scalar(select(func.count()).where(VideoObject.video_id == video_id)) or 0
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


def list_objects(session: Session, *, video_id: int) -> list[VideoObject]:
    ready_video(session, video_id=video_id)
    return list(
        session.scalars(
            select(VideoObject).where(VideoObject.video_id == video_id).order_by(VideoObject.id)
        )
    )


def update_object(
    session: Session, *, object_id: int, data: ObjectUpdate, user: User
) -> VideoObject:
    """Change label or boxes if ``data.base_revision`` is current (row locked); 409 otherwise."""
    obj = session.scalars(
        select(VideoObject).where(VideoObject.id == object_id).with_for_update()
    ).one_or_none()
    if obj is None:
        raise NotFound(f"object {object_id} does not exist")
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
