"""Point tracks: create, edit with optimistic concurrency, history, and assist previews.

Every save validates the keyframes against the video, recomputes the dense track through
``assist.track.dense_track`` (the one place interpolation lives) on the video's stored flow
once its ``flow`` job has made it ready, and appends a revision. The flow store is opened per
request: that reads only its metadata (1.5 ms for a 48-frame video), small beside a solve.
Solved gaps are kept in a process-wide :class:`GapCache` keyed by the flow store (where it
is and which writing of it: ``FlowStore.identity``), so a save re-solves only the gaps next
to the keyframes it changed.
An edit names the revision it was based on; a stale one is a 409 and changes nothing.
A delete keeps the row and its revisions (``deleted_at``) so that it can be restored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from assist.hints import click_hints
from assist.keyframes import Keyframe, KeyframeError, parse_keyframes
from assist.track import DenseTrack, GapCache, dense_track
from opticalflow.store import FlowStore
from server.auth import has_role
from server.db.models import Track, TrackRevision, User, Video, VideoObject, utcnow
from server.errors import Conflict, Forbidden, NotFound, Unprocessable
from server.media import MediaStore
from server.schemas.tracks import HintsOut, TrackCreate, TrackUpdate
from server.services.lookup import get_or_404
from server.services.videos import get_video, ready_video


def _checked(video: Video, raw: list[dict[str, Any]]) -> list[Keyframe]:
    assert video.n_frames is not None and video.width is not None and video.height is not None
    try:
        return parse_keyframes(raw, video.n_frames, video.width, video.height)
    except KeyframeError as exc:
        raise Unprocessable(str(exc)) from exc


@dataclass(frozen=True)
class PreparedTrack:
    """Checked keyframes and their dense track, computed before any write transaction so
    that the assist's work never holds the database's write lock."""

    video_id: int
    keyframes: list[Keyframe]
    interpolation: str
    dense: DenseTrack

    def columns(self) -> dict[str, Any]:
        return {
            "keyframes": [kf.as_dict() for kf in self.keyframes],
            "interpolation": self.interpolation,
            "points": self.dense.points_json(),
            "occluded": [bool(o) for o in self.dense.occluded],
            "method": self.dense.method,
            "note": self.dense.note,
        }


GAPS = GapCache(max_gaps=20_000)


def video_flow(media: MediaStore, video: Video) -> tuple[FlowStore | None, tuple | None]:
    """The video's stored flow when its ``flow`` job has finished (else ``None``), and a key
    that changes whenever that flow is written anew."""
    if video.flow_status != "ready" or (video.n_frames or 0) < 2:
        return None, None
    store = FlowStore.open(media.flow_location(video.id))
    return store, store.identity


def prepare(
    session: Session,
    *,
    media: MediaStore,
    video_id: int,
    keyframes: list[dict[str, Any]],
    interpolation: str,
) -> PreparedTrack:
    """Validate ``keyframes`` against the video and compute the dense track (reads only)."""
    video = ready_video(session, video_id=video_id)
    checked = _checked(video, keyframes)
    assert video.n_frames is not None
    flow, key = (None, None)
    if interpolation not in ("linear", "imported"):
        flow, key = video_flow(media, video)
    dense = dense_track(
        checked,
        video.n_frames,
        interpolation,  # type: ignore[arg-type]
        flow,
        cache=GAPS,
        flow_key=key,
    )
    return PreparedTrack(video_id, checked, interpolation, dense)


def prepare_update(
    session: Session, *, media: MediaStore, track_id: int, data: TrackUpdate
) -> PreparedTrack:
    row = session.execute(
        select(Track.video_id, Track.interpolation).where(Track.id == track_id)
    ).one_or_none()
    if row is None:
        raise NotFound(f"track {track_id} does not exist")
    return prepare(
        session,
        media=media,
        video_id=row.video_id,
        keyframes=data.keyframes,
        interpolation=data.interpolation or row.interpolation,
    )


def create_track(
    session: Session,
    *,
    prepared: PreparedTrack,
    data: TrackCreate,
    user: User,
    provenance: dict[str, Any] | None = None,
    commit: bool = True,
) -> Track:
    """Store a new draft track at revision 1 (``provenance``: where it came from, for
    example the suggestion it was accepted from); without ``commit`` the caller commits."""
    get_video(session, video_id=prepared.video_id, lock="keep")  # deleted meanwhile: 404
    if data.object_id is not None:
        obj = session.get(VideoObject, data.object_id)
        if obj is None or obj.video_id != prepared.video_id or obj.deleted_at is not None:
            raise Unprocessable(
                f"object {data.object_id} is not an object of video {prepared.video_id}"
            )
    track = Track(
        video_id=prepared.video_id,
        object_id=data.object_id,
        revision=1,
        tag=data.tag,
        provenance=provenance,
        created_by=user.id,
        updated_by=user.id,
        **prepared.columns(),
    )
    session.add(track)
    session.flush()
    session.add(revision_of(track, user))
    if commit:
        session.commit()
    return track


def revision_of(track: Track, user: User) -> TrackRevision:
    """The revision row that records ``track`` as it is now, saved by ``user``."""
    return TrackRevision(
        track_id=track.id,
        revision=track.revision,
        keyframes=track.keyframes,
        tag=track.tag,
        interpolation=track.interpolation,
        author_id=user.id,
    )


def check_live(track: Track) -> None:
    """404 for a deleted track, saying how it comes back."""
    if track.deleted_at is not None:
        raise NotFound(
            f"track {track.id} was deleted; a lead (or whoever deleted it) can restore it "
            f"with POST /api/tracks/{track.id}/restore"
        )


def check_visible_frame(track: Track) -> None:
    """409 for a track that is occluded on every frame: nothing to review or export."""
    if all(track.occluded):
        raise Conflict(
            f"track {track.id} is not visible on any frame: add an ENTER keyframe or delete it"
        )


def get_track(session: Session, *, track_id: int) -> Track:
    track = get_or_404(session, Track, track_id, what="track")
    check_live(track)
    return track


def list_tracks(session: Session, *, video_id: int, deleted: bool = False) -> list[Track]:
    """The video's tracks, or (``deleted``) the ones deleted and not restored."""
    ready_video(session, video_id=video_id)
    gone = Track.deleted_at.is_not(None) if deleted else Track.deleted_at.is_(None)
    return list(
        session.scalars(select(Track).where(Track.video_id == video_id, gone).order_by(Track.id))
    )


def _locked(session: Session, track_id: int) -> Track:
    return get_or_404(session, Track, track_id, what="track", lock=True)


def check_may_delete(track: Track, user: User) -> None:
    """The author deletes a draft; a track in review or accepted needs a lead."""
    if has_role(user.role, "lead"):
        return
    if track.state != "draft":  # a state, as a PUT in review is: 409
        raise Conflict(
            f"track {track.id} is {track.state.replace('_', ' ')}; only a lead may delete it now"
        )
    if track.created_by != user.id:
        raise Forbidden(f"only its author or a lead may delete track {track.id}")


def delete_track(session: Session, *, track_id: int, user: User) -> Track:
    """Delete a track, keeping it and its revisions: it leaves every list, task, figure and
    export until :func:`restore_track`."""
    track = _locked(session, track_id)
    check_live(track)
    check_may_delete(track, user)
    track.deleted_at, track.deleted_by = utcnow(), user.id
    session.commit()
    return track


def check_may_restore(deleted_by: int | None, user: User, what: str) -> None:
    if deleted_by != user.id and not has_role(user.role, "lead"):
        raise Forbidden(f"only a lead or whoever deleted {what} may restore it")


def restore_track(session: Session, *, track_id: int, user: User) -> Track:
    """Bring a deleted track back as it was (a lead, or whoever deleted it)."""
    track = _locked(session, track_id)
    if track.deleted_at is None:
        raise Conflict(f"track {track_id} is not deleted")
    check_may_restore(track.deleted_by, user, f"track {track_id}")
    if track.object_id is not None:
        obj = session.get(VideoObject, track.object_id)
        if obj is not None and obj.deleted_at is not None:
            raise Conflict(
                f"track {track_id} belongs to deleted object {obj.id}; restore the object "
                f"(POST /api/objects/{obj.id}/restore)"
            )
    track.deleted_at, track.deleted_by = None, None
    session.commit()
    return track


def hints(session: Session, *, media: MediaStore, track_id: int) -> HintsOut:
    """Where to click next on the stored track (``assist.hints``), from the video's flow."""
    track = get_track(session, track_id=track_id)
    video = ready_video(session, video_id=track.video_id)
    flow, _ = video_flow(media, video)
    if flow is None or track.interpolation == "imported":
        note = "an imported track has no hints" if flow else "the video's flow is not ready yet"
        return HintsOut(doubt=[None] * len(track.points), next_click=None, exits=[], note=note)
    points = np.array([p if p is not None else (np.nan, np.nan) for p in track.points], float)
    found = click_hints(
        flow, points, np.array(track.occluded, bool), _checked(video, track.keyframes)
    )
    return HintsOut(doubt=found.doubt, next_click=found.next_click, exits=found.exits, note=None)


def list_revisions(session: Session, *, track_id: int) -> list[TrackRevision]:
    get_or_404(session, Track, track_id, what="track")  # a deleted one's history stays readable
    return list(
        session.scalars(
            select(TrackRevision)
            .where(TrackRevision.track_id == track_id)
            .order_by(TrackRevision.revision)
        )
    )


def update_track(
    session: Session,
    *,
    track_id: int,
    data: TrackUpdate,
    prepared: PreparedTrack,
    user: User,
    reviewing: bool = False,
) -> Track:
    """Save a new revision if ``data.base_revision`` is current; 409 otherwise.

    The row is locked (``FOR UPDATE`` on PostgreSQL; SQLite's write transaction is exclusive
    already), so the revision check and the write are one step. A track in review changes
    only as its reviewer's correction (``reviewing``: ``services.workflow`` checks the review
    task and commits the round with the revision).
    """
    track = _locked(session, track_id)
    check_live(track)
    if track.created_by != user.id and not has_role(user.role, "reviewer"):
        raise Forbidden("annotators may edit only their own tracks")
    if track.state == "in_review" and not reviewing:
        raise Conflict(
            f"track {track_id} is in review; only its reviewer changes it now "
            f"(POST /api/tracks/{track_id}/review)"
        )
    if track.revision != data.base_revision:
        raise Conflict(
            f"track {track_id} is at revision {track.revision}, but this edit was based on "
            f"revision {data.base_revision}; reload it and apply your change again"
        )
    for name, value in prepared.columns().items():
        setattr(track, name, value)
    track.revision += 1
    if data.tag is not None:
        track.tag = data.tag
    track.updated_by, track.updated_at = user.id, utcnow()
    session.add(revision_of(track, user))
    if reviewing:
        session.flush()
    else:
        session.commit()
    return track
