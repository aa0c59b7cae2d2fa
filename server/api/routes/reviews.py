"""Refinement rounds of a track: submit, review (agree or correct), rounds, comments."""

from fastapi import APIRouter

from server.api.deps import Db, ReviewerOnVisibleTrack, State, VisibleTrack
from server.errors import Conflict
from server.ids import Id
from server.schemas.comments import CommentIn, CommentPublic
from server.schemas.reviews import ReviewIn, ReviewOut, RoundPublic
from server.schemas.tracks import TrackPublic
from server.services import visibility, workflow

router = APIRouter(tags=["reviews"])


@router.post("/tracks/{track_id}/submit", response_model=TrackPublic)
def submit(track_id: Id, user: VisibleTrack, db: Db) -> TrackPublic:
    """Hand a draft track to review (state ``in_review``, a review task for someone else)."""
    with db.write() as session:
        if visibility.is_second_track(session, track_id):
            raise Conflict(
                f"track {track_id} is a double-annotation track, kept for the agreement report "
                "and never reviewed; complete the double task instead"
            )
        return TrackPublic.model_validate(
            workflow.submit_track(session, track_id=track_id, user=user)
        )


@router.post("/tracks/{track_id}/review", response_model=ReviewOut)
def review(
    track_id: Id, body: ReviewIn, user: ReviewerOnVisibleTrack, db: Db, state: State
) -> ReviewOut:
    """The verdict of the holder of the track's review task: ``agree`` or ``correct``."""
    with db.read() as session:
        correction = workflow.prepare_correction(
            session,
            media=state.media,
            track_id=track_id,
            keyframes=body.keyframes,
            interpolation=body.interpolation,
        )
    with db.write() as session:
        track = workflow.review(
            session,
            track_id=track_id,
            user=user,
            verdict=body.verdict,
            base_revision=body.base_revision,
            comment=body.comment,
            correction=correction,
            interpolation=body.interpolation,
        )
        last = workflow.last_round(session, track_id=track_id)
        open_round = last.number if last is not None and last.verdict is None else None
        return ReviewOut(track=TrackPublic.model_validate(track), next_round=open_round)


@router.get("/tracks/{track_id}/rounds", response_model=list[RoundPublic])
def rounds(track_id: Id, _: VisibleTrack, db: Db) -> list[RoundPublic]:
    """Every round of the track: who edited, who reviewed, the verdict, the diff."""
    with db.read() as session:
        return [
            RoundPublic.model_validate(r) for r in workflow.list_rounds(session, track_id=track_id)
        ]


@router.post("/tracks/{track_id}/comments", response_model=CommentPublic, status_code=201)
def add_comment(track_id: Id, body: CommentIn, user: VisibleTrack, db: Db) -> CommentPublic:
    """Pin a comment to a frame of the track."""
    with db.write() as session:
        return CommentPublic.model_validate(
            workflow.add_comment(session, track_id=track_id, t=body.t, text=body.text, user=user)
        )


@router.get("/tracks/{track_id}/comments", response_model=list[CommentPublic])
def list_comments(track_id: Id, _: VisibleTrack, db: Db) -> list[CommentPublic]:
    """The track's comments, by frame."""
    with db.read() as session:
        return [
            CommentPublic.model_validate(c)
            for c in workflow.list_comments(session, track_id=track_id)
        ]
