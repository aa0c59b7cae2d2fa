"""Task queues: objects per video, points per object, review per round, claimed with leases.

- Tasks are made deterministically whenever a queue is read or claimed from: an ``objects``
  task for every ready video, a ``points`` task for every object of a video whose objects
  task is done. Review tasks come from ``services.workflow`` (one per round). A unique
  ``key`` per task and ``INSERT ... ON CONFLICT DO NOTHING`` keep concurrent callers from
  making one twice.
- ``claim_next`` hands out the oldest task the caller may take, with a lease of the project's
  ``lease_minutes``. The claim is a compare-and-set ``UPDATE ... WHERE status = 'open' OR the
  lease has expired``; only a row count of one wins, so one task never goes to two people.
  An expired lease is noticed at the next claim: no timers. Reviews of a project whose
  ``review_order`` is ``model_score`` go most suspicious first (``services.scores``).
- The holder extends the lease with heartbeats (which also count as active time), releases
  the task, or completes it (objects and points; a review completes with its verdict).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import and_, or_, select, update
from sqlalchemy.orm import Session
from sqlalchemy.sql.elements import ColumnElement

from server.auth import has_role
from server.db.engine import upsert_insert
from server.db.models import (
    Project,
    ProjectMember,
    ReviewRound,
    Task,
    Track,
    User,
    Video,
    VideoObject,
    utcnow,
)
from server.errors import Conflict, Forbidden, Unprocessable
from server.services import double, visibility, workflow
from server.services.lookup import get_or_404
from server.services.projects import get_project
from server.services.scores import order_reviews

KINDS = ("objects", "points", "review", "double")


@dataclass(frozen=True)
class TaskView:
    """A task with what a person needs to see about it (``state`` shows expired leases as
    ``open`` and reviews nobody may take as ``waiting``, with the ``reason``)."""

    task: Task
    state: str
    reason: str | None
    assignee: str | None
    round_number: int | None
    excluded: list[int]


# --- making tasks -------------------------------------------------------------------------
def ensure_tasks(session: Session, *, project_id: int | None = None) -> None:
    """Add the objects and points tasks that are due (idempotent; the caller commits)."""
    videos = select(Video.id, Video.project_id).where(Video.status == "ready")
    if project_id is not None:
        videos = videos.where(Video.project_id == project_id)
    rows: list[dict[str, Any]] = [
        _row(f"objects:v{vid}", pid, vid, "objects") for vid, pid in session.execute(videos)
    ]
    objects_done = (
        select(VideoObject.id, VideoObject.video_id, Task.project_id)
        .join(Task, and_(Task.video_id == VideoObject.video_id, Task.kind == "objects"))
        .where(Task.status == "done")
    )
    if project_id is not None:
        objects_done = objects_done.where(Task.project_id == project_id)
    rows += [
        _row(f"points:o{oid}", pid, vid, "points", object_id=oid)
        for oid, vid, pid in session.execute(objects_done)
    ]
    existing = set(session.scalars(select(Task.key).where(Task.kind != "review")))
    missing = [r for r in rows if r["key"] not in existing]
    if missing:
        session.execute(
            upsert_insert(session, Task)
            .values(missing)
            .on_conflict_do_nothing(index_elements=["key"])
        )


def _row(key: str, project_id: int, video_id: int, kind: str, **extra: Any) -> dict[str, Any]:
    return {
        "key": key,
        "project_id": project_id,
        "video_id": video_id,
        "kind": kind,
        "status": "open",
        "created_at": utcnow(),
        "object_id": extra.get("object_id"),
    }


def of_live_work() -> ColumnElement[bool]:
    """Tasks whose track and object are not deleted: a deleted one's tasks are out of every
    queue and list until it is restored, and then go on where they were."""
    dead_tracks = select(Track.id).where(Track.deleted_at.is_not(None))
    dead_objects = select(VideoObject.id).where(VideoObject.deleted_at.is_not(None))
    return and_(
        or_(Task.track_id.is_(None), Task.track_id.not_in(dead_tracks)),
        or_(Task.object_id.is_(None), Task.object_id.not_in(dead_objects)),
    )


# --- claiming -----------------------------------------------------------------------------
def _available(now: datetime) -> ColumnElement[bool]:
    return or_(Task.status == "open", and_(Task.status == "claimed", Task.lease_expires_at <= now))


def claim_next(
    session: Session, *, user: User, kind: str, project_id: int | None = None
) -> Task | None:
    """The caller's held task of ``kind``, else the oldest one they may take (claimed now),
    else None."""
    if kind not in KINDS:
        raise Unprocessable(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    needed = "reviewer" if kind == "review" else "annotator"
    memberships = select(ProjectMember.project_id, ProjectMember.role).where(
        ProjectMember.user_id == user.id
    )
    roles: dict[int, str] = {pid: role for pid, role in session.execute(memberships)}
    if project_id is not None:
        get_project(session, project_id=project_id)
        if project_id not in roles:
            raise Forbidden(f"you are not a member of project {project_id}")
        roles = {project_id: roles[project_id]}
    allowed = [pid for pid, role in roles.items() if has_role(role, needed)]
    if roles and not allowed:
        held = ", ".join(sorted(set(roles.values())))
        raise Forbidden(f"{kind} tasks need the {needed} role in a project; you are {held}")
    ensure_tasks(session, project_id=project_id)
    now = utcnow()
    scope = [Task.kind == kind, Task.project_id.in_(allowed), of_live_work()]
    held = session.scalars(
        select(Task)
        .where(
            *scope,
            Task.status == "claimed",
            Task.assignee_id == user.id,
            Task.lease_expires_at > now,
        )
        .order_by(Task.id)
        .limit(1)
    ).first()
    if held is not None:
        session.commit()
        return held
    # While someone annotates a video blind, no other task of it may show them its tracks.
    blind = visibility.blind_videos(session, user=user) if kind != "double" else set()
    candidates = session.execute(
        select(Task.id, ReviewRound.excluded, Project.lease_minutes, Task.video_id)
        .join(Project, Project.id == Task.project_id)
        .outerjoin(ReviewRound, ReviewRound.id == Task.round_id)
        .where(*scope, _available(now))
        .order_by(Task.id)
    ).all()
    if kind == "review":  # a project may put the most suspicious tracks (model score) first
        candidates = order_reviews(session, candidates)
    for task_id, excluded, lease_minutes, video_id in candidates:
        if (excluded and user.id in excluded) or video_id in blind:
            continue
        if kind == "double" and not double.may_take(session, video_id=video_id, user=user):
            continue
        claimed = session.execute(
            update(Task)
            .where(Task.id == task_id, _available(now))
            .values(
                status="claimed",
                assignee_id=user.id,
                claimed_at=now,
                lease_expires_at=now + timedelta(minutes=lease_minutes),
            )
            .execution_options(synchronize_session=False)
        )
        if claimed.rowcount == 1:  # type: ignore[attr-defined]
            task = session.get(Task, task_id, populate_existing=True)
            assert task is not None
            workflow.record(
                session,
                user=user,
                video=_video(session, task),
                stage=kind,
                action="claim",
                task=task,
            )
            session.commit()
            return task
    session.commit()
    return None


def _video(session: Session, task: Task) -> Video:
    video = session.get(Video, task.video_id)
    assert video is not None
    return video


def locked_task(session: Session, *, task_id: int) -> Task:
    return get_or_404(session, Task, task_id, what="task", lock=True)


def get_task(session: Session, *, task_id: int) -> Task:
    return get_or_404(session, Task, task_id, what="task")


def heartbeat(session: Session, *, task_id: int, user: User) -> Task:
    """Extend the holder's lease by the project's lease time; counts as active time."""
    task = locked_task(session, task_id=task_id)
    workflow.check_holder(task, user)
    project = session.get(Project, task.project_id)
    assert project is not None
    task.lease_expires_at = utcnow() + timedelta(minutes=project.lease_minutes)
    workflow.record(
        session,
        user=user,
        video=_video(session, task),
        stage=task.kind,
        action="heartbeat",
        task=task,
    )
    session.commit()
    return task


def release(session: Session, *, task_id: int, user: User) -> Task:
    """Give the task back to the queue (its holder, or a lead)."""
    task = locked_task(session, task_id=task_id)
    if not has_role(user.role, "lead"):
        workflow.check_holder(task, user)
    elif task.status == "done":
        raise Conflict(f"task {task.id} is done already")
    holder = session.get(User, task.assignee_id) if task.assignee_id is not None else None
    _release(session, task, holder)
    session.commit()
    return task


def release_held(
    session: Session,
    *,
    user: User,
    kinds: tuple[str, ...] | None = None,
    project_id: int | None = None,
) -> list[int]:
    """Give every task ``user`` holds (of ``kinds``; None: all; in ``project_id``; None: any)
    back to the queue, as when a lead deactivates them, takes away a role those tasks need
    or takes them out of a project (the caller commits)."""
    query = select(Task).where(Task.assignee_id == user.id, Task.status == "claimed")
    if kinds is not None:
        query = query.where(Task.kind.in_(kinds))
    if project_id is not None:
        query = query.where(Task.project_id == project_id)
    held = list(session.scalars(query.with_for_update()))
    for task in held:
        _release(session, task, user)
    return [task.id for task in held]


def _release(session: Session, task: Task, holder: User | None) -> None:
    """Back to the queue; the release is a moment of the holder's work (accounting)."""
    if holder is not None:
        workflow.record(
            session,
            user=holder,
            video=_video(session, task),
            stage=task.kind,
            action="release",
            task=task,
        )
    _to_queue(task)


def _to_queue(task: Task) -> None:
    task.status, task.assignee_id, task.lease_expires_at, task.claimed_at = "open", None, None, None


def assign(session: Session, *, task_id: int, user_id: int | None) -> Task:
    """A lead gives the task to ``user_id`` (a fresh lease), or back to the queue (None)."""
    task = locked_task(session, task_id=task_id)
    if task.status == "done":
        raise Conflict(f"task {task.id} is done already")
    if user_id is None:
        _to_queue(task)
        session.commit()
        return task
    target = session.get(User, user_id)
    if target is None or not target.active:
        raise Unprocessable(f"user {user_id} does not exist or is not active")
    role = _roles(session, task.project_id).get(target.id)
    if role is None:
        raise Conflict(f"{target.username} is not a member of project {task.project_id}")
    if task.kind == "review":
        if not has_role(role, "reviewer"):
            raise Conflict(f"{target.username} is {role}; reviews need the reviewer role")
        round_ = session.get(ReviewRound, task.round_id)
        if round_ is not None and target.id in round_.excluded:
            raise Conflict(
                f"{target.username} may not review round {round_.number} of track "
                f"{task.track_id}: they edited it, edited it last, or agreed with it already"
            )
        if task.video_id in visibility.blind_videos(session, user=target):
            raise Conflict(
                f"{target.username} is annotating video {task.video_id} independently "
                "(double annotation) and may not see its tracks yet"
            )
    if task.kind == "double":
        double.check_may_take(session, task=task, user=target)
    project = session.get(Project, task.project_id)
    assert project is not None
    now = utcnow()
    task.status, task.assignee_id, task.claimed_at = "claimed", target.id, now
    task.lease_expires_at = now + timedelta(minutes=project.lease_minutes)
    session.commit()
    return task


# --- completing ---------------------------------------------------------------------------
def complete(session: Session, *, task_id: int, user: User) -> Task:
    """Finish an objects task (then its points tasks are due) or a points task (its tracks go
    to review); 409 with what is missing otherwise."""
    task = locked_task(session, task_id=task_id)
    workflow.check_holder(task, user)
    video = _video(session, task)
    project = session.get(Project, task.project_id)
    assert project is not None and video.n_frames is not None
    if task.kind == "review":
        raise Conflict(
            f"a review task ends with its verdict: POST /api/tracks/{task.track_id}/review"
        )
    if task.kind == "objects":
        _check_objects(session, video=video, project=project)
    elif task.kind == "double":
        double.check_complete(session, task=task, user=user)
    else:
        _submit_points(session, task=task, project=project, user=user)
    task.status, task.completed_at, task.lease_expires_at = "done", utcnow(), None
    workflow.record(session, user=user, video=video, stage=task.kind, action="complete", task=task)
    session.flush()
    ensure_tasks(session, project_id=task.project_id)
    session.commit()
    return task


def due_frames(n_frames: int, interval: int) -> list[int]:
    """Frames that need a drawn box: 0, interval, 2*interval, ... and the last frame."""
    frames = list(range(0, n_frames, interval))
    return frames if frames[-1] == n_frames - 1 else [*frames, n_frames - 1]


def _check_objects(session: Session, *, video: Video, project: Project) -> None:
    assert video.n_frames is not None
    objects = list(
        session.scalars(
            select(VideoObject).where(
                VideoObject.video_id == video.id, VideoObject.deleted_at.is_(None)
            )
        )
    )
    if not objects:
        raise Conflict(
            f"video {video.id} has no objects yet: add 1 to {project.max_objects} before completing"
        )
    due = due_frames(video.n_frames, project.box_interval)
    for obj in objects:
        missing = [t for t in due if str(t) not in obj.boxes]
        if missing:
            raise Conflict(
                f"object {obj.label!r} needs a box on frames {', '.join(map(str, missing))} "
                f"(one every {project.box_interval} frames and on the last)"
            )


def _submit_points(session: Session, *, task: Task, project: Project, user: User) -> None:
    obj = session.get(VideoObject, task.object_id)
    assert obj is not None
    tracks = list(
        session.scalars(
            select(Track)
            .where(Track.object_id == obj.id, Track.deleted_at.is_(None))
            .order_by(Track.id)
            .with_for_update()
        )
    )
    if len(tracks) < project.points_per_object:
        raise Conflict(
            f"object {obj.label!r} has {len(tracks)} of its {project.points_per_object} "
            "point tracks"
        )
    for track in tracks:
        if track.state == "draft":
            workflow.submit_locked(session, track=track, user=user)


# --- the lead's view ----------------------------------------------------------------------
def list_tasks(session: Session, *, project_id: int) -> list[TaskView]:
    """Every task of the project, oldest first, with state, assignee and why it waits."""
    get_project(session, project_id=project_id)
    ensure_tasks(session, project_id=project_id)
    session.commit()
    users = {u.id: u for u in session.scalars(select(User))}
    roles = _roles(session, project_id)
    rounds = {
        r.id: r
        for r in session.scalars(
            select(ReviewRound)
            .join(Task, Task.round_id == ReviewRound.id)
            .where(Task.project_id == project_id)
        )
    }
    now = utcnow()
    tasks = session.scalars(
        select(Task).where(Task.project_id == project_id, of_live_work()).order_by(Task.id)
    )
    return [
        describe(t, users=users, roles=roles, round_=rounds.get(t.round_id or 0), now=now)
        for t in tasks
    ]


def view(session: Session, *, task: Task) -> TaskView:
    users = {u.id: u for u in session.scalars(select(User))}
    round_ = session.get(ReviewRound, task.round_id) if task.round_id else None
    roles = _roles(session, task.project_id)
    return describe(task, users=users, roles=roles, round_=round_, now=utcnow())


def _roles(session: Session, project_id: int) -> dict[int, str]:
    """Member id -> role in the project."""
    rows = session.execute(
        select(ProjectMember.user_id, ProjectMember.role).where(
            ProjectMember.project_id == project_id
        )
    )
    return {user_id: role for user_id, role in rows}


def describe(
    task: Task,
    *,
    users: dict[int, User],
    roles: dict[int, str],
    round_: ReviewRound | None,
    now: datetime,
) -> TaskView:
    """What the task board shows of a task (``roles``: its project's members and roles)."""
    excluded = list(round_.excluded) if round_ is not None else []
    holder = users.get(task.assignee_id) if task.assignee_id else None
    state, reason = task.status, None
    if task.status == "claimed" and task.lease_expires_at and task.lease_expires_at <= now:
        state = "open"
        reason = (
            f"the lease of {holder.username if holder else 'a deleted user'} expired at "
            f"{task.lease_expires_at:%Y-%m-%d %H:%M} UTC; back in the queue"
        )
    if state == "open" and task.kind == "review":
        reviewers = [
            u
            for u in users.values()
            if u.active and u.id in roles and has_role(roles[u.id], "reviewer")
        ]
        if not any(u.id not in excluded for u in reviewers):
            state = "waiting"
            names = [users[i].username for i in excluded if i in users]
            reason = (
                f"needs a reviewer other than {_and(names)}"
                if names
                else "needs a member with the reviewer role"
            )
    return TaskView(
        task=task,
        state=state,
        reason=reason,
        assignee=holder.username if holder and task.status != "open" else None,
        round_number=round_.number if round_ is not None else None,
        excluded=excluded,
    )


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"
