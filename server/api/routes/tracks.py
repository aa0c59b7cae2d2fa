"""Point tracks and assist previews."""

from typing import Annotated

from fastapi import APIRouter, Query

from server.api.deps import (
    CreatorOnVideo,
    Db,
    EditableTrack,
    OnVideo,
    State,
    VisibleTrack,
    VisibleVideo,
)
from server.auth import has_role
from server.errors import Forbidden
from server.ids import Id
from server.schemas.tracks import (
    HintsOut,
    InterpolateIn,
    InterpolateOut,
    TrackCreate,
    TrackPublic,
    TrackRevisionPublic,
    TrackUpdate,
)
from server.services import tracks

router = APIRouter(tags=["tracks"])


@router.post("/videos/{video_id}/tracks", response_model=TrackPublic, status_code=201)
def create_track(
    video_id: Id, body: TrackCreate, user: CreatorOnVideo, db: Db, state: State
) -> TrackPublic:
    """Create a track from keyframes; the dense track is computed and stored."""
    with db.read() as session:
        prepared = tracks.prepare(
            session,
            media=state.media,
            video_id=video_id,
            keyframes=body.keyframes,
            interpolation=body.interpolation,
        )
    with db.write() as session:
        track = tracks.create_track(session, prepared=prepared, data=body, user=user)
    return TrackPublic.model_validate(track)


@router.get("/videos/{video_id}/tracks", response_model=list[TrackPublic])
def list_tracks(
    video_id: Id,
    user: VisibleVideo,
    db: Db,
    deleted: Annotated[
        bool, Query(description="the deleted tracks instead, to restore (leads)")
    ] = False,
) -> list[TrackPublic]:
    """Every track of a video (that you may see: see ``services.double``)."""
    if deleted and not has_role(user.role, "lead"):
        raise Forbidden("only a lead may list the deleted tracks")
    with db.read() as session:
        found = tracks.list_tracks(session, video_id=video_id, deleted=deleted)
        return [TrackPublic.model_validate(t) for t in found if t.id not in user.hidden]


@router.get("/tracks/{track_id}", response_model=TrackPublic)
def get_track(track_id: Id, _: VisibleTrack, db: Db) -> TrackPublic:
    """One track."""
    with db.read() as session:
        return TrackPublic.model_validate(tracks.get_track(session, track_id=track_id))


@router.put("/tracks/{track_id}", response_model=TrackPublic)
def update_track(
    track_id: Id, body: TrackUpdate, user: EditableTrack, db: Db, state: State
) -> TrackPublic:
    """Save a new revision; 409 when ``base_revision`` is not the current revision."""
    with db.read() as session:
        prepared = tracks.prepare_update(session, media=state.media, track_id=track_id, data=body)
    with db.write() as session:
        track = tracks.update_track(
            session, track_id=track_id, data=body, prepared=prepared, user=user
        )
    return TrackPublic.model_validate(track)


@router.delete("/tracks/{track_id}", status_code=204)
def delete_track(track_id: Id, user: EditableTrack, db: Db) -> None:
    """Delete a track (its author while it is a draft, else a lead). It leaves lists, tasks,
    figures and exports; it and its revisions are kept, to restore."""
    with db.write() as session:
        tracks.delete_track(session, track_id=track_id, user=user)


@router.post("/tracks/{track_id}/restore", response_model=TrackPublic)
def restore_track(track_id: Id, user: VisibleTrack, db: Db) -> TrackPublic:
    """Undo a delete (a lead, or whoever deleted it)."""
    with db.write() as session:
        return TrackPublic.model_validate(
            tracks.restore_track(session, track_id=track_id, user=user)
        )


@router.get("/tracks/{track_id}/revisions", response_model=list[TrackRevisionPublic])
def list_revisions(track_id: Id, _: VisibleTrack, db: Db) -> list[TrackRevisionPublic]:
    """Every saved revision of a track, oldest first."""
    with db.read() as session:
        return [
            TrackRevisionPublic.model_validate(r)
            for r in tracks.list_revisions(session, track_id=track_id)
        ]


@router.get("/tracks/{track_id}/hints", response_model=HintsOut)
def track_hints(track_id: Id, _: VisibleTrack, db: Db, state: State) -> HintsOut:
    """Where to click next on the track as saved: the frame the flow doubts most and the
    frames where an EXIT is proposed."""
    with db.read() as session:
        return tracks.hints(session, media=state.media, track_id=track_id)


@router.post("/videos/{video_id}/interpolate", response_model=InterpolateOut)
def interpolate(
    video_id: Id, body: InterpolateIn, _: OnVideo, db: Db, state: State
) -> InterpolateOut:
    """Preview the dense track for keyframes without saving anything."""
    with db.read() as session:
        dense = tracks.prepare(
            session,
            media=state.media,
            video_id=video_id,
            keyframes=body.keyframes,
            interpolation=body.interpolation,
        ).dense
    return InterpolateOut(
        points=dense.points_json(),
        occluded=[bool(o) for o in dense.occluded],
        method=dense.method,
        note=dense.note,
    )
