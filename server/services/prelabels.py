"""Pre-labels: TAP-Net suggestions for query points, and accepting one as a track.

- ``request_prelabels`` checks the request against the video (nothing is stored on a 4xx),
  fixes the query points — the given ones, or M points sampled uniformly inside each
  object's stage-1 boxes, at the boxes' frames in turn — and queues a ``prelabel`` job
  (``server.jobs.model_jobs``) that stores one :class:`Suggestion` per point.
- Suggestions are machine-made and kept apart from tracks. ``accept`` turns one into an
  ordinary draft track: the fewest keyframes (greedily) whose dense track through
  ``assist.track.dense_track`` — the same interpolation as any save, on the video's flow
  when it is ready — reproduces the prediction within :data:`ACCEPT_TOLERANCE_PX` on every
  visible frame, with the same visibility. The track's ``provenance`` names the suggestion
  and the model; corrections then work as on any track.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from assist.keyframes import Keyframe
from assist.track import dense_track
from server.db.models import Job, Project, Suggestion, User, VideoObject, utcnow
from server.errors import Conflict, NotFound, Unprocessable
from server.jobs.outbox import enqueue
from server.media import MediaStore
from server.schemas.model import AcceptIn, PrelabelIn, QueryPoint
from server.schemas.tracks import TrackCreate
from server.services import tracks as track_service
from server.services.videos import get_video, ready_video

ACCEPT_TOLERANCE_PX = 1.0
EDGE = 1e-3  # keyframes stay this far inside the image's right and bottom edges


def request_prelabels(
    session: Session, *, video_id: int, data: PrelabelIn, user: User
) -> tuple[Job, list[QueryPoint]]:
    """Check the request, fix its query points and queue the job (the caller commits)."""
    video = ready_video(session, video_id=video_id)
    assert video.n_frames is not None and video.width is not None and video.height is not None
    if data.points is not None and (data.points_per_object or data.object_ids):
        raise Unprocessable("give either points or points_per_object/object_ids, not both")
    objects = {
        o.id: o
        for o in session.scalars(
            select(VideoObject).where(
                VideoObject.video_id == video_id, VideoObject.deleted_at.is_(None)
            )
        )
    }
    if data.points is not None:
        queries = data.points
        for i, q in enumerate(queries):
            if not 0 <= q.t < video.n_frames:
                raise Unprocessable(
                    f"points.{i}: frame t={q.t} is outside the video (0..{video.n_frames - 1})"
                )
            if not (0 <= q.x <= video.width and 0 <= q.y <= video.height):
                raise Unprocessable(
                    f"points.{i}: ({q.x}, {q.y}) is outside the image "
                    f"(0..{video.width} x 0..{video.height})"
                )
            if q.object_id is not None and q.object_id not in objects:
                raise Unprocessable(
                    f"points.{i}: object {q.object_id} is not an object of video {video_id}"
                )
    else:
        chosen = data.object_ids or sorted(objects)
        for oid in chosen:
            if oid not in objects:
                raise Unprocessable(f"object {oid} is not an object of video {video_id}")
        boxed = [objects[oid] for oid in chosen if objects[oid].boxes]
        if not boxed:
            raise Conflict(
                f"video {video_id} has no objects with stage-1 boxes to sample points in; "
                "draw boxes first or send points"
            )
        project = session.get(Project, video.project_id)
        assert project is not None
        per_object = data.points_per_object or project.points_per_object
        queries = sample_in_boxes(boxed, per_object, video.width, video.height, data.seed)
    job = enqueue(
        session,
        "prelabel",
        {
            "video_id": video_id,
            "user_id": user.id,
            "queries": [q.model_dump() for q in queries],
        },
    )
    return job, list(queries)


def sample_in_boxes(
    objects: list[VideoObject], per_object: int, width: int, height: int, seed: int
) -> list[QueryPoint]:
    """``per_object`` points uniformly inside each object's boxes, cycling through its box
    frames in order; reproducible for the same ``seed``."""
    out = []
    for obj in objects:
        rng = np.random.default_rng([seed, obj.id])
        frames = sorted(obj.boxes, key=int)
        for i in range(per_object):
            t = frames[i % len(frames)]
            x0, y0, x1, y1 = obj.boxes[t]
            x0, x1 = sorted((min(max(x0, 0.0), width - EDGE), min(max(x1, 0.0), width - EDGE)))
            y0, y1 = sorted((min(max(y0, 0.0), height - EDGE), min(max(y1, 0.0), height - EDGE)))
            out.append(
                QueryPoint(
                    t=int(t),
                    x=float(rng.uniform(x0, x1)),
                    y=float(rng.uniform(y0, y1)),
                    object_id=obj.id,
                )
            )
    return out


def list_suggestions(session: Session, *, video_id: int, status: str | None) -> list[Suggestion]:
    ready_video(session, video_id=video_id)
    query = select(Suggestion).where(Suggestion.video_id == video_id)
    if status is not None:
        query = query.where(Suggestion.status == status)
    return list(session.scalars(query.order_by(Suggestion.id)))


def get_suggestion(session: Session, *, suggestion_id: int) -> Suggestion:
    suggestion = session.get(Suggestion, suggestion_id)
    if suggestion is None:
        raise NotFound(f"suggestion {suggestion_id} does not exist")
    return suggestion


def keyframes_for(
    points: np.ndarray,
    occluded: np.ndarray,
    interpolation: str,
    flow: Any = None,
    tolerance: float = ACCEPT_TOLERANCE_PX,
    cache: Any = None,
    flow_key: Any = None,
) -> list[Keyframe]:
    """Sparse keyframes whose dense track reproduces ``points`` ``[T, 2]`` within
    ``tolerance`` px wherever ``occluded`` ``[T]`` is false (occluded elsewhere).

    Every visible run gets an ``ENTER`` and an ``EXIT``; then, round after round, each gap
    whose dense track strays more than ``tolerance`` gets a ``MOVE`` at its worst frame.
    Keyframe frames are exact, so this ends (at worst with a keyframe on every frame).
    """
    n_frames = len(points)
    visible = ~np.asarray(occluded, dtype=bool)
    kinds: dict[int, str] = {}
    runs = []
    t = 0
    while t < n_frames:
        if not visible[t]:
            t += 1
            continue
        start = t
        while t + 1 < n_frames and visible[t + 1]:
            t += 1
        runs.append((start, t))
        t += 1
    one_frame = {a for a, b in runs if a == b}
    for a, b in runs:
        kinds[a], kinds[b] = "ENTER", "EXIT"

    def build() -> list[Keyframe]:
        out = []
        for t in sorted(kinds):
            x, y = float(points[t, 0]), float(points[t, 1])
            if t in one_frame:
                out += [Keyframe(t, x, y, "ENTER"), Keyframe(t, x, y, "EXIT")]
            else:
                out.append(Keyframe(t, x, y, kinds[t]))  # type: ignore[arg-type]
        return out

    while True:
        keyframes = build()
        dense = dense_track(
            keyframes,
            n_frames,
            interpolation,
            flow,
            cache=cache,
            flow_key=flow_key,  # type: ignore[arg-type]
        )
        error = np.where(visible, np.linalg.norm(dense.points - points, axis=1), 0.0)
        error = np.nan_to_num(error, nan=np.inf)
        marks = sorted(kinds)
        added = False
        for a, b in zip(marks[:-1], marks[1:], strict=True):
            if kinds[a] == "EXIT" or b - a < 2:
                continue
            worst = a + 1 + int(np.argmax(error[a + 1 : b]))
            if error[worst] > tolerance:
                kinds[worst] = "MOVE"
                added = True
        if not added:
            return keyframes


def prepare_accept(
    session: Session, *, media: MediaStore, suggestion_id: int, data: AcceptIn
) -> tuple[track_service.PreparedTrack, TrackCreate]:
    """The keyframes and dense track of the track an open suggestion would become (reads
    only, so the assist's work holds no write lock); :func:`record_accepted` stores it."""
    suggestion = get_suggestion(session, suggestion_id=suggestion_id)
    if suggestion.status == "accepted":
        raise Conflict(
            f"suggestion {suggestion_id} was accepted already, as track {suggestion.track_id}"
        )
    video = ready_video(session, video_id=suggestion.video_id)
    assert video.width is not None and video.height is not None and video.n_frames is not None
    occluded = np.array(suggestion.occluded, dtype=bool)
    if occluded.all():
        raise Conflict(
            f"suggestion {suggestion_id} is occluded on every frame: nothing to make a track of"
        )
    points = np.array([p if p is not None else (0.0, 0.0) for p in suggestion.points], float)
    points[:, 0] = points[:, 0].clip(0, video.width - EDGE)
    points[:, 1] = points[:, 1].clip(0, video.height - EDGE)
    flow, key = (None, None)
    if data.interpolation != "linear":
        flow, key = track_service.video_flow(media, video)
    keyframes = keyframes_for(
        points, occluded, data.interpolation, flow, cache=track_service.GAPS, flow_key=key
    )
    body = TrackCreate(
        keyframes=[kf.as_dict() for kf in keyframes],
        tag=data.tag,
        object_id=data.object_id if data.object_id is not None else suggestion.object_id,
        interpolation=data.interpolation,
    )
    prepared = track_service.prepare(
        session,
        media=media,
        video_id=video.id,
        keyframes=body.keyframes,
        interpolation=body.interpolation,
    )
    return prepared, body


def record_accepted(
    session: Session,
    *,
    suggestion_id: int,
    prepared: track_service.PreparedTrack,
    body: TrackCreate,
    user: User,
) -> Any:
    """Store the track prepared by :func:`accept` and mark the suggestion (one transaction;
    409 when someone accepted it meanwhile)."""
    # The video first, then the suggestion: the order delete_video takes them in (it locks
    # the video, then its cascade the suggestions), so the two never deadlock.
    get_video(session, video_id=prepared.video_id, lock="keep")
    suggestion = session.scalars(
        select(Suggestion).where(Suggestion.id == suggestion_id).with_for_update()
    ).one_or_none()
    if suggestion is None:
        raise NotFound(f"suggestion {suggestion_id} does not exist")
    if suggestion.status == "accepted":
        raise Conflict(
            f"suggestion {suggestion_id} was accepted already, as track {suggestion.track_id}"
        )
    suggestion.status = "accepted"  # committed with the track, under the row lock
    suggestion.accepted_by, suggestion.accepted_at = user.id, utcnow()
    provenance = {
        "suggestion_id": suggestion.id,
        "model": suggestion.model,
        "checkpoint_sha256": suggestion.checkpoint_sha256,
    }
    track = track_service.create_track(
        session, prepared=prepared, data=body, user=user, provenance=provenance
    )
    suggestion.track_id = track.id
    session.commit()
    return track
