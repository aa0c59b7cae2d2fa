"""Accounting for the lead's dashboard: progress, active time, clicks, rounds, annotators.

Active time comes from each user's timeline of moments of work: activity rows (claims,
heartbeats, submits, reviews, completions, releases) and the track revisions they saved.
The time between two consecutive moments counts when it is at most the project's
``idle_seconds``; longer gaps are idle and count for nothing. A counted gap belongs to the
later moment's task, video and stage; a track edit, which names no task, belongs to the task
of the moment before it when that was on the same video, else to stage ``points`` of its
video without a task (or ``review`` when the edit was a reviewer's correction).

Clicks are keyframes: per visible segment (``ENTER (MOVE)* EXIT?``) of every hand-made
track (imported tracks excluded), with the segment's length in frames (to the end of the
video when it has no ``EXIT``).
"""

from __future__ import annotations

import csv
import io
from collections import Counter, defaultdict
from dataclasses import dataclass
from datetime import datetime
from statistics import mean
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.models import (
    Activity,
    DoubleTrack,
    Project,
    ReviewRound,
    Task,
    Track,
    TrackRevision,
    User,
    Video,
    VideoObject,
)
from server.services.projects import get_project
from server.services.tasks import ensure_tasks, of_live_work

STAGES = ("objects", "points", "review")
DOUBLE = "double"  # the stage of double-annotation tasks (``services.double``)


@dataclass
class _Moment:
    at: datetime
    video_id: int
    task_id: int | None
    stage: str | None


def active_time(
    session: Session, *, project: Project
) -> dict[tuple[int, int | None, int, str], float]:
    """Seconds of active time per ``(user_id, task_id, video_id, stage)``."""
    moments: dict[int, list[_Moment]] = defaultdict(list)
    for row in session.scalars(select(Activity).where(Activity.project_id == project.id)):
        moments[row.user_id].append(_Moment(row.at, row.video_id, row.task_id, row.stage))
    corrections = {
        (track_id, revision)
        for track_id, revision in session.execute(
            select(ReviewRound.track_id, ReviewRound.result_revision).where(
                ReviewRound.verdict == "correct"
            )
        )
    }
    edits = session.execute(
        select(
            TrackRevision.author_id,
            TrackRevision.created_at,
            TrackRevision.track_id,
            TrackRevision.revision,
            Track.video_id,
        )
        .join(Track, Track.id == TrackRevision.track_id)
        .join(Video, Video.id == Track.video_id)
        .where(Video.project_id == project.id, TrackRevision.author_id.is_not(None))
    )
    for author, at, track_id, revision, video_id in edits:
        stage = "review" if (track_id, revision) in corrections else None
        moments[author].append(_Moment(at, video_id, None, stage))
    seconds: dict[tuple[int, int | None, int, str], float] = defaultdict(float)
    for user_id, timeline in moments.items():
        timeline.sort(key=lambda m: m.at)
        for before, after in zip(timeline, timeline[1:], strict=False):
            if after.task_id is None and before.video_id == after.video_id:
                after.task_id = before.task_id
                after.stage = after.stage or before.stage
            after.stage = after.stage or "points"
            gap = (after.at - before.at).total_seconds()
            if gap <= project.idle_seconds:
                seconds[(user_id, after.task_id, after.video_id, after.stage)] += gap
    return dict(seconds)


def segments(keyframes: list[dict[str, Any]], n_frames: int) -> list[tuple[int, int]]:
    """``(clicks, frames)`` per visible segment of a keyframe list."""
    out: list[tuple[int, int]] = []
    start, clicks = None, 0
    for kf in sorted(keyframes, key=lambda k: (k["t"], k["kind"] != "ENTER")):
        if kf["kind"] == "ENTER":
            start, clicks = kf["t"], 1
        elif start is not None:
            clicks += 1
            if kf["kind"] == "EXIT":
                out.append((clicks, kf["t"] - start + 1))
                start = None
    if start is not None:
        out.append((clicks, n_frames - start))
    return out


def _mean(values: list[float]) -> float | None:
    return round(mean(values), 3) if values else None


def _counts(tasks: list[Task], kind: str) -> dict[str, int]:
    mine = [t for t in tasks if t.kind == kind]
    states = Counter(t.status for t in mine)
    return {
        "total": len(mine),
        "open": states["open"],
        "claimed": states["claimed"],
        "done": states["done"],
    }


def dashboard(session: Session, *, project_id: int) -> dict[str, Any]:
    """Progress per stage and video, and the accounting figures (see the module notes)."""
    project = get_project(session, project_id=project_id)
    ensure_tasks(session, project_id=project_id)
    session.commit()
    videos = list(
        session.scalars(select(Video).where(Video.project_id == project_id).order_by(Video.id))
    )
    tasks = list(session.scalars(select(Task).where(Task.project_id == project_id, of_live_work())))
    tracks = list(  # deleted ones are out of every figure until restored
        session.scalars(
            select(Track)
            .join(Video, Video.id == Track.video_id)
            .where(Video.project_id == project_id, Track.deleted_at.is_(None))
            .order_by(Track.id)
        )
    )
    rounds = list(
        session.scalars(select(ReviewRound).where(ReviewRound.track_id.in_([t.id for t in tracks])))
    )
    users = {u.id: u.username for u in session.scalars(select(User))}
    time = active_time(session, project=project)
    # Second annotations (double annotation) are work, counted per person, but not the
    # video's tracks: they are never submitted, so they would keep it at "points" for good.
    seconds = set(session.scalars(select(DoubleTrack.second_track_id)))
    first_round = [t for t in tracks if t.id not in seconds]

    reviewed: Counter[int] = Counter(r.track_id for r in rounds if r.verdict is not None)
    # A video's annotators are the people whose annotations are stored: the authors of its
    # tracks' revisions and of its objects (not whoever merely spent time on it or agreed).
    people: dict[int, set[int]] = defaultdict(set)
    video_of = {t.id: t.video_id for t in tracks}
    for track_id, author in session.execute(
        select(TrackRevision.track_id, TrackRevision.author_id).where(
            TrackRevision.track_id.in_(list(video_of))
        )
    ):
        if author is not None:
            people[video_of[track_id]].add(author)
    for video_id, author in session.execute(
        select(VideoObject.video_id, VideoObject.created_by).where(
            VideoObject.video_id.in_([v.id for v in videos]), VideoObject.deleted_at.is_(None)
        )
    ):
        if author is not None:
            people[video_id].add(author)

    per_video = []
    all_segments: list[tuple[int, int]] = []
    for video in videos:
        mine = [t for t in first_round if t.video_id == video.id]
        segs = [
            s
            for t in mine
            if t.interpolation != "imported"
            for s in segments(t.keyframes, video.n_frames or 0)
        ]
        all_segments += segs
        states = Counter(t.state for t in mine)
        video_tasks = [t for t in tasks if t.video_id == video.id]
        per_video.append(
            {
                "video_id": video.id,
                "name": video.name,
                "stage": _stage(video, video_tasks, states),
                "tasks": {kind: _counts(video_tasks, kind) for kind in STAGES},
                "tracks": {s: states[s] for s in ("draft", "in_review", "accepted")},
                "annotators": len(people[video.id]),
                "active_seconds": round(sum(s for k, s in time.items() if k[2] == video.id), 3),
                "segments": len(segs),
                "clicks_per_segment": _mean([c for c, _ in segs]),
                "frames_per_segment": _mean([f for _, f in segs]),
                "rounds_per_track": _mean([reviewed[t.id] for t in mine if reviewed[t.id]]),
            }
        )
    by_user: dict[int, dict[str, float]] = defaultdict(lambda: dict.fromkeys(STAGES, 0.0))
    for (user_id, _, _, stage), s in time.items():
        by_user[user_id][stage] = by_user[user_id].get(stage, 0.0) + s  # "double" when any
    work = _work_per_user(session, tasks=tasks, tracks=tracks, rounds=rounds)
    for user_id in work.keys() - by_user.keys():  # work without counted time is listed too
        by_user[user_id] = dict.fromkeys(STAGES, 0.0)
    return {
        "project_id": project.id,
        "settings": {
            "max_objects": project.max_objects,
            "points_per_object": project.points_per_object,
            "box_interval": project.box_interval,
            "min_review_rounds": project.min_review_rounds,
            "lease_minutes": project.lease_minutes,
            "idle_seconds": project.idle_seconds,
        },
        "progress": {
            **{kind: _counts(tasks, kind) for kind in (*STAGES, DOUBLE)},
            "tracks": {
                s: sum(1 for t in first_round if t.state == s)
                for s in ("draft", "in_review", "accepted")
            },
        },
        "totals": {
            "active_seconds": round(sum(time.values()), 3),
            "segments": len(all_segments),
            "clicks": sum(c for c, _ in all_segments),
            "clicks_per_segment": _mean([c for c, _ in all_segments]),
            "frames_per_segment": _mean([f for _, f in all_segments]),
            "rounds_per_track": _mean([n for n in reviewed.values()]),
            "annotators_per_video": _mean([len(people[v.id]) for v in videos if people[v.id]]),
        },
        "videos": per_video,
        "users": [
            {
                "user_id": uid,
                "username": users.get(uid, "?"),
                "active_seconds": round(sum(stages.values()), 3),
                "by_stage": {k: round(v, 3) for k, v in stages.items()},
                **work.get(uid, _no_work()),
            }
            for uid, stages in sorted(by_user.items())
        ],
        "time": [
            {
                "user_id": uid,
                "username": users.get(uid, "?"),
                "task_id": task_id,
                "video_id": video_id,
                "stage": stage,
                "active_seconds": round(s, 3),
            }
            for (uid, task_id, video_id, stage), s in sorted(
                time.items(), key=lambda kv: (kv[0][0], kv[0][2], kv[0][1] or 0, kv[0][3])
            )
        ],
    }


def _no_work() -> dict[str, int]:
    return {"tasks_done": 0, "tracks_created": 0, "revisions_saved": 0, "reviews": 0}


def _work_per_user(
    session: Session, *, tasks: list[Task], tracks: list[Track], rounds: list[ReviewRound]
) -> dict[int, dict[str, int]]:
    """Per user: tasks completed (objects, points, double), tracks created, revisions saved
    and review verdicts given."""
    work: dict[int, dict[str, int]] = defaultdict(_no_work)
    for task in tasks:
        if task.status == "done" and task.kind != "review" and task.assignee_id is not None:
            work[task.assignee_id]["tasks_done"] += 1
    for track in tracks:
        if track.created_by is not None:
            work[track.created_by]["tracks_created"] += 1
    for author in session.scalars(
        select(TrackRevision.author_id).where(TrackRevision.track_id.in_([t.id for t in tracks]))
    ):
        if author is not None:
            work[author]["revisions_saved"] += 1
    for round_ in rounds:
        if round_.verdict is not None and round_.reviewer_id is not None:
            work[round_.reviewer_id]["reviews"] += 1
    return dict(work)


def _stage(video: Video, tasks: list[Task], states: Counter[str]) -> str:
    """Where a video stands: its ingest status, then objects, points, review, done, from its
    tracks as much as from its tasks (tracks made outside the task queue count too)."""
    if video.status != "ready":
        return video.status
    by_kind = {kind: [t for t in tasks if t.kind == kind] for kind in STAGES}
    objects_open = not by_kind["objects"] or any(t.status != "done" for t in by_kind["objects"])
    if objects_open and not sum(states.values()):
        return "objects"
    points_open = not objects_open and any(t.status != "done" for t in by_kind["points"])
    if points_open or states["draft"]:
        return "points"
    if states["in_review"] or not states["accepted"]:
        return "review"
    return "done"


VIDEO_COLUMNS = [
    "video_id",
    "name",
    "stage",
    "objects_done",
    "objects_total",
    "points_done",
    "points_total",
    "reviews_done",
    "reviews_total",
    "tracks_draft",
    "tracks_in_review",
    "tracks_accepted",
    "annotators",
    "active_seconds",
    "segments",
    "clicks_per_segment",
    "frames_per_segment",
    "rounds_per_track",
]
TIME_COLUMNS = ["user_id", "username", "task_id", "video_id", "stage", "active_seconds"]
USER_COLUMNS = [
    "user_id",
    "username",
    "active_seconds",
    *(f"{stage}_seconds" for stage in (*STAGES, DOUBLE)),
    *_no_work(),
]


def dashboard_csv(data: dict[str, Any], *, table: str) -> str:
    """The dashboard as CSV: one row per video (``videos``) or per user, task, video and
    stage of active time (``time``) or per user (``users``)."""
    out = io.StringIO()
    if table == "users":
        writer = csv.DictWriter(out, USER_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for u in data["users"]:
            writer.writerow(
                {
                    **{k: u[k] for k in USER_COLUMNS if k in u},
                    "username": _cell(u["username"]),
                    **{
                        f"{stage}_seconds": u["by_stage"].get(stage, 0.0)
                        for stage in (*STAGES, DOUBLE)
                    },
                }
            )
        return out.getvalue()
    if table == "time":
        writer = csv.DictWriter(out, TIME_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows({**row, "username": _cell(row["username"])} for row in data["time"])
        return out.getvalue()
    writer = csv.DictWriter(out, VIDEO_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for v in data["videos"]:
        writer.writerow(
            {
                **{k: v[k] for k in VIDEO_COLUMNS if k in v},
                "name": _cell(v["name"]),
                **{
                    f"{'reviews' if kind == 'review' else kind}_{n}": v["tasks"][kind][n]
                    for kind in STAGES
                    for n in ("done", "total")
                },
                **{f"tracks_{s}": v["tracks"][s] for s in ("draft", "in_review", "accepted")},
            }
        )
    return out.getvalue()


def _cell(text: str) -> str:
    """Text a spreadsheet will not run as a formula."""
    return f"'{text}" if text[:1] in ("=", "+", "-", "@") else text
