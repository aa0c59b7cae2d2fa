"""Pre-labels: the tracker's suggestions for query points, and accepting one as a track.

- ``request_prelabels`` checks the request against the video (nothing is stored on a 4xx),
  fixes the query points — the given ones, or M points sampled uniformly inside each
  object's stage-1 boxes, at the boxes' frames in turn — and queues a ``prelabel`` job
  (``server.jobs.prelabel_jobs``: two-stage tracking on the video's flow) that stores one
  :class:`Suggestion` per point.
- Suggestions are machine-made and kept apart from tracks. ``request_accept`` checks and
  queues an ``accept`` job, which runs ``prepare_accept`` and ``record_accepted``: an
  ordinary draft track with the few keyframes an annotator would have clicked. ``ENTER`` and
  ``EXIT`` go where the tracker sees the point appear and disappear (:func:`visibility_of`:
  flickers of its occlusion check shorter than :data:`MIN_RUN` frames ignored, the query frame
  visible, so never before the query unless the tracker saw it there), a keyframe on the
  query itself, then (:func:`keyframes_for`) ``MOVE`` keyframes until the track's dense
  points through ``assist.track.dense_track`` — the same interpolation as any save, on the
  video's flow when it is ready — reproduce the suggestion within
  :data:`ACCEPT_TOLERANCE_PX` at 256x256 scale on every frame it sees. The track's
  ``provenance`` names the suggestion and the model; corrections then work as on any track.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from assist.keyframes import Keyframe
from assist.track import Limits, dense_track
from server.db.models import Job, Project, Suggestion, Track, User, VideoObject, utcnow
from server.errors import Conflict, Unprocessable
from server.jobs.outbox import enqueue
from server.media import MediaStore
from server.schemas.model import AcceptIn, PrelabelIn, QueryPoint
from server.schemas.tracks import TrackCreate
from server.services import tracks as track_service
from server.services.lookup import get_or_404
from server.services.videos import get_video, ready_video

ACCEPT_TOLERANCE_PX = 1.0
"""How far (px at 256x256: x scaled by 256 / width, y by 256 / height, as TAP-Vid measures)
the accepted track may stray from the suggestion on any frame the suggestion sees."""
MIN_RUN = 3
"""Frames: the tracker's occlusion runs shorter than this between visible frames are taken as
visible (a flicker of its forward-backward check, not an occluder an annotator would mark),
then its visible runs shorter than this as occluded (unless the query frame is in them)."""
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
    return get_or_404(session, Suggestion, suggestion_id, what="suggestion")


def runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` frames of each run of true values in ``mask`` ``[T]``."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def visibility_of(occluded: np.ndarray, query_t: int, min_run: int = MIN_RUN) -> np.ndarray:
    """``[T]`` bool, where the accepted track sees the point: the tracker's ``occluded``
    ``[T]`` with occlusions shorter than ``min_run`` frames between visible frames filled,
    then visible runs shorter than ``min_run`` dropped, the query frame always visible."""
    visible = ~np.asarray(occluded, bool)
    visible[query_t] = True
    for a, b in runs_of(~visible):
        if a > 0 and b < len(visible) - 1 and b - a + 1 < min_run:
            visible[a : b + 1] = True
    for a, b in runs_of(visible):
        if b - a + 1 < min_run and not a <= query_t <= b:
            visible[a : b + 1] = False
    return visible


def fill_gaps(points: np.ndarray, known: np.ndarray) -> np.ndarray:
    """``points`` ``[T, 2]`` with the frames not ``known`` interpolated linearly between the
    known ones (held beyond the first and last)."""
    t = np.arange(len(points))
    have = np.flatnonzero(known)
    return np.stack([np.interp(t, have, points[have, i]) for i in range(2)], axis=1)


def keyframes_for(
    points: np.ndarray,
    visible: np.ndarray,
    interpolation: str,
    flow: Any = None,
    *,
    query_t: int | None = None,
    scale: tuple[float, float] = (1.0, 1.0),
    tolerance: float = ACCEPT_TOLERANCE_PX,
    cache: Any = None,
    flow_key: Any = None,
    limits: Limits | None = None,
    progress: Callable[[], None] | None = None,
) -> list[Keyframe]:
    """Sparse keyframes whose dense track reproduces ``points`` ``[T, 2]`` within
    ``tolerance`` (px after multiplying x and y by ``scale``) wherever ``visible`` ``[T]``,
    and is occluded elsewhere.

    Every visible run gets an ``ENTER`` and an ``EXIT`` (none for a run that lasts to the
    last frame: the dense track follows the flow there after its last keyframe), and the run
    holding ``query_t`` a keyframe there, the point the tracker was asked about. Then, round
    after round, each gap (and each open run's tail) whose dense track strays more than
    ``tolerance`` gets a ``MOVE`` at its worst frame. Keyframe frames are exact, so this ends
    (at worst with a keyframe on every frame). ``progress`` is called once a round.
    """
    n_frames = len(points)
    visible = np.asarray(visible, bool)
    kinds: dict[int, str] = {}
    runs = runs_of(visible)
    for a, b in runs:
        kinds[a] = "ENTER"
        if b < n_frames - 1 or a == b:  # a run of one frame: ENTER and EXIT there
            kinds[b] = "EXIT"
    if query_t is not None and visible[query_t] and query_t not in kinds:
        kinds[query_t] = "MOVE"
    one_frame = {a for a, b in runs if a == b}
    weights = np.asarray(scale, float)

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
            keyframes, n_frames, interpolation, flow,  # type: ignore[arg-type]
            cache=cache, flow_key=flow_key, limits=limits or Limits(),
        )  # fmt: skip
        if progress is not None:
            progress()
        error = np.linalg.norm((dense.points - points) * weights, axis=1)
        error = np.where(visible, np.nan_to_num(error, nan=np.inf), 0.0)
        marks = sorted(kinds)
        bounds = list(zip(marks[:-1], marks[1:], strict=True))
        if kinds[marks[-1]] != "EXIT" and marks[-1] < n_frames - 1:
            bounds.append((marks[-1], n_frames))  # the open run's tail
        added = False
        for a, b in bounds:
            if kinds[a] == "EXIT" or b - a < 2:
                continue
            worst = a + 1 + int(np.argmax(error[a + 1 : b]))
            if error[worst] > tolerance:
                kinds[worst] = "MOVE"
                added = True
        if not added:
            return keyframes


def request_accept(
    session: Session, *, suggestion_id: int, data: AcceptIn, user: User
) -> tuple[Job, Suggestion]:
    """Check that the suggestion can become a track and queue the ``accept`` job that fits
    its keyframes (the caller commits). Asked again while that job is queued or running, it
    answers the same job; 409 once the suggestion is accepted or when it sees nothing."""
    # two requests at once: the second waits here, then finds the first one's job
    suggestion = get_or_404(session, Suggestion, suggestion_id, what="suggestion", lock=True)
    if suggestion.status == "accepted":
        raise Conflict(
            f"suggestion {suggestion_id} was accepted already, as track {suggestion.track_id}"
        )
    ready_video(session, video_id=suggestion.video_id)
    if all(suggestion.occluded):
        raise Conflict(
            f"suggestion {suggestion_id} is occluded on every frame: nothing to make a track of"
        )
    if data.object_id is not None:
        obj = session.get(VideoObject, data.object_id)
        if obj is None or obj.video_id != suggestion.video_id or obj.deleted_at is not None:
            raise Unprocessable(
                f"object {data.object_id} is not an object of video {suggestion.video_id}"
            )
    running = session.scalars(
        select(Job).where(Job.kind == "accept", Job.status.in_(("queued", "running")))
    )
    for job in running:
        if job.payload.get("suggestion_id") == suggestion_id:
            return job, suggestion
    payload = {
        "suggestion_id": suggestion_id,
        "video_id": suggestion.video_id,  # the job's project, for who may see it
        "user_id": user.id,
        "body": data.model_dump(),
    }
    return enqueue(session, "accept", payload), suggestion


def prepare_accept(
    session: Session,
    *,
    media: MediaStore,
    suggestion_id: int,
    data: AcceptIn,
    progress: Callable[[], None] | None = None,
) -> tuple[track_service.PreparedTrack, TrackCreate]:
    """The keyframes and dense track of the track an open suggestion would become (reads
    only, so the assist's work holds no write lock; minutes on a long video, which is why
    the ``accept`` job runs it); :func:`record_accepted` stores it."""
    suggestion = get_suggestion(session, suggestion_id=suggestion_id)
    video = ready_video(session, video_id=suggestion.video_id)
    assert video.width is not None and video.height is not None and video.n_frames is not None
    query_t = min(max(int(suggestion.query["t"]), 0), video.n_frames - 1)
    visible = visibility_of(np.array(suggestion.occluded, dtype=bool), query_t)
    points = np.array([p if p is not None else (np.nan, np.nan) for p in suggestion.points])
    points[query_t] = suggestion.query["x"], suggestion.query["y"]  # the click itself
    points = fill_gaps(points, np.isfinite(points).all(axis=1))
    points[:, 0] = points[:, 0].clip(0, video.width - EDGE)
    points[:, 1] = points[:, 1].clip(0, video.height - EDGE)
    flow, key = (None, None)
    if data.interpolation != "linear":
        flow, key = track_service.video_flow(media, video)
    keyframes = keyframes_for(
        points,
        visible,
        data.interpolation,
        flow,
        query_t=query_t,
        scale=(256 / video.width, 256 / video.height),
        cache=track_service.GAPS,
        flow_key=key,
        limits=Limits(seconds=float("inf")),  # no request waits on this
        progress=progress,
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
) -> Track:
    """Store the track prepared by :func:`prepare_accept` and mark the suggestion accepted,
    in ``session``'s transaction (the caller commits); 409 when it was accepted meanwhile."""
    # The video first, then the suggestion: the order delete_video takes them in (it locks
    # the video, then its cascade the suggestions), so the two never deadlock.
    get_video(session, video_id=prepared.video_id, lock="keep")
    suggestion = get_or_404(session, Suggestion, suggestion_id, what="suggestion", lock=True)
    if suggestion.status == "accepted":
        raise Conflict(
            f"suggestion {suggestion_id} was accepted already, as track {suggestion.track_id}"
        )
    provenance = {
        "suggestion_id": suggestion.id,
        "model": suggestion.model,
        "checkpoint_sha256": suggestion.checkpoint_sha256,
    }
    track = track_service.create_track(
        session, prepared=prepared, data=body, user=user, provenance=provenance, commit=False
    )
    suggestion.status = "accepted"
    suggestion.accepted_by, suggestion.accepted_at = user.id, utcnow()
    suggestion.track_id = track.id
    return track
