"""The ``score`` job kind: one submitted revision of a track scored for the reviewers.

The score is made from the video itself, not from the model (``services.scores``,
``server.evidence``): its frames, read once each and resized to 256x256 grey (so a long
1080p video costs 64 KiB a frame), and its stored flow, read as the chains need it; before
that flow is ready, or with flow switched off, from flow computed here on those frames.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from server.db.models import ReviewRound, Track, TrackScore, Video
from server.evidence import SIZE
from server.jobs.context import JobContext
from server.jobs.media_jobs import read_frame
from server.services.scores import score_revision
from server.services.tracks import video_flow


def run_score(context: JobContext, payload: dict[str, Any]) -> None:
    """Score one submitted revision of a track (``services.scores.score_revision``) and
    store it; a revision scored already (a further round of it) is left as it is."""
    track_id, revision = int(payload["track_id"]), int(payload["revision"])
    with context.db.read() as session:
        if session.scalar(
            select(TrackScore.id).where(
                TrackScore.track_id == track_id, TrackScore.revision == revision
            )
        ):
            return  # scored already (a further round of the same revision)
        track = session.get(Track, track_id)
        round_ = session.get(ReviewRound, int(payload["round_id"]))
        if track is None or round_ is None:
            return  # deleted meanwhile: nothing to score
        annotated = list(round_.points)
        video = session.get(Video, track.video_id)
        if video is None or video.status != "ready":
            raise LookupError(f"video {track.video_id} is gone or not ready")
        session.expunge(video)
    assert video.n_frames is not None and video.width is not None and video.height is not None
    context.progress(0.0, force=True)
    frames = np.empty((video.n_frames, SIZE, SIZE), np.uint8)
    for t in range(video.n_frames):
        grey = cv2.cvtColor(
            read_frame(context.media, video.id, t, video.frame_ext), cv2.COLOR_RGB2GRAY
        )
        frames[t] = cv2.resize(grey, (SIZE, SIZE), interpolation=cv2.INTER_AREA)
        context.progress(0.5 * (t + 1) / video.n_frames)
    flow, _ = video_flow(context.media, video)
    result = score_revision(frames, flow, annotated, (video.width, video.height))
    with context.db.write() as session:
        session.add(
            TrackScore(track_id=track_id, revision=revision, checkpoint_sha256=None, **result)
        )
        try:
            session.commit()
        except IntegrityError:  # another job scored the same revision meanwhile: keep that
            session.rollback()


def fail_score(context: JobContext, payload: dict[str, Any], error: str) -> None:
    """Nothing to undo: a failed score job leaves the revision unscored (its job says why)."""
