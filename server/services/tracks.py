"""Point tracks: create, edit with optimistic concurrency, history, and assist previews.

Every save validates the keyframes against the video, recomputes the dense track through
``assist.track.dense_track`` (the one place interpolation lives) and appends a revision.
An edit names the revision it was based on; a stale one is a 409 and changes nothing.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from assist.keyframes import Keyframe, KeyframeError, parse_keyframes
from assist.track import DenseTrack, dense_track
from server.auth import has_role
from server.db.models import Track, TrackRevision, User, Video, VideoObject, utcnow
from server.errors import Conflict, Forbidden, NotFound, Unprocessable
from server.schemas import TrackCreate, TrackUpdate
from server.services.videos import ready_video


def _checked(video: Video, raw: list[dict[str, Any]]) -> list[Keyframe]:
    assert video.n_frames is not None and video.width is not None and video.height is not None
    try:
        return parse_keyframes(raw, video.n_frames, video.width, video.height)
    except KeyframeError as exc:
        raise Unprocessable(str(exc)) from exc


def interpolate(
    session: Session, *, video_id: int, keyframes: list[dict[str, Any]], interpolation: str
) -> DenseTrack:
    video = ready_video(session, video_id=video_id)
    assert video.n_frames is not None
    return dense_track(_checked(video, keyframes), video.n_frames, interpolation)  # type: ignore[arg-type]


def _dense_fields(dense: DenseTrack, keyframes: list[Keyframe]) -> dict[str, Any]:
    return {
        "keyframes": [kf.as_dict() for kf in keyframes],
        "points": dense.points_json(),
        "occluded": [bool(o) for o in dense.occluded],
        "method": dense.method,
        "note": dense.note,
    }


def create_track(session: Session, *, video_id: int, data: TrackCreate, user: User) -> Track:
    video = ready_video(session, video_id=video_id)
    if data.object_id is not None:
        obj = session.get(VideoObject, data.object_id)
        if obj is None or obj.video_id != video_id:
            raise Unprocessable(f"object {data.object_id} is not an object of video {video_id}")
    keyframes = _checked(video, data.keyframes)
    assert video.n_frames is not None
    dense = dense_track(keyframes, video.n_frames, data.interpolation)
    track = Track(
        video_id=video_id,
        object_id=data.object_id,
        revision=1,
        tag=data.tag,
        interpolation=data.interpolation,
        created_by=user.id,
        updated_by=user.id,
        **_dense_fields(dense, keyframes),
    )
    session.add(track)
    session.flush()
    session.add(
        TrackRevision(
            track_id=track.id,
            revision=1,
            keyframes=track.keyframes,
            tag=track.tag,
            interpolation=track.interpolation,
            author_id=user.id,
        )
    )
    session.commit()
    return track


def get_track(session: Session, *, track_id: int) -> Track:
    track = session.get(Track, track_id)
    if track is None:
        raise NotFound(f"track {track_id} does not exist")
    return track


def list_tracks(session: Session, *, video_id: int) -> list[Track]:
    ready_video(session, video_id=video_id)
    return list(session.scalars(select(Track).where(Track.video_id == video_id).order_by(Track.id)))


def list_revisions(session: Session, *, track_id: int) -> list[TrackRevision]:
    get_track(session, track_id=track_id)
    return list(
        session.scalars(
            select(TrackRevision)
            .where(TrackRevision.track_id == track_id)
            .order_by(TrackRevision.revision)
        )
    )


def update_track(session: Session, *, track_id: int, data: TrackUpdate, user: User) -> Track:
    """Save a new revision if ``data.base_revision`` is current; 409 otherwise."""
    track = get_track(session, track_id=track_id)
    if track.created_by != user.id and not has_role(user.role, "reviewer"):
        raise Forbidden("annotators may edit only their own tracks")
    video = ready_video(session, video_id=track.video_id)
    keyframes = _checked(video, data.keyframes)
    interpolation = data.interpolation or track.interpolation
    tag = data.tag if data.tag is not None else track.tag
    assert video.n_frames is not None
    dense = dense_track(keyframes, video.n_frames, interpolation)  # type: ignore[arg-type]
    new_revision = data.base_revision + 1
    changed = session.execute(
        update(Track)
        .where(Track.id == track_id, Track.revision == data.base_revision)
        .values(
            revision=new_revision,
            tag=tag,
            interpolation=interpolation,
            updated_by=user.id,
            updated_at=utcnow(),
            **_dense_fields(dense, keyframes),
        )
        .execution_options(synchronize_session=False)
    ).rowcount
    if changed != 1:
        session.rollback()
        current = session.scalar(select(Track.revision).where(Track.id == track_id))
        raise Conflict(
            f"track {track_id} is at revision {current}, but this edit was based on revision "
            f"{data.base_revision}; reload it and apply your change again"
        )
    session.add(
        TrackRevision(
            track_id=track_id,
            revision=new_revision,
            keyframes=[kf.as_dict() for kf in keyframes],
            tag=tag,
            interpolation=interpolation,
            author_id=user.id,
        )
    )
    session.commit()
    session.refresh(track)
    return track
