"""Task queues: claim the next task, hold it with heartbeats, release or complete it."""

from fastapi import APIRouter, Response

from server.api.deps import CurrentUser, Db, LeadOfProject, LeadOnTask, OnTask, State
from server.ids import Id
from server.schemas.tasks import TaskAssign, TaskKind, TaskPublic
from server.services import double, tasks

router = APIRouter(tags=["tasks"])


def task_public(view: tasks.TaskView) -> TaskPublic:
    """The body of a task as ``tasks.view`` describes it."""
    t = view.task
    return TaskPublic(
        id=t.id,
        kind=t.kind,
        project_id=t.project_id,
        video_id=t.video_id,  # type: ignore[arg-type]
        object_id=t.object_id,
        track_id=t.track_id,
        round=view.round_number,
        state=view.state,
        reason=view.reason,  # type: ignore[arg-type]
        assignee_id=t.assignee_id if view.assignee else None,
        assignee=view.assignee,
        excluded=view.excluded,
        lease_expires_at=t.lease_expires_at,
        claimed_at=t.claimed_at,
        completed_at=t.completed_at,
        created_at=t.created_at,
    )


@router.get(
    "/tasks/next",
    response_model=TaskPublic,
    responses={204: {"description": "no task you may take"}},
)
def next_task(
    user: CurrentUser, db: Db, state: State, kind: TaskKind, project_id: Id | None = None
) -> TaskPublic | Response:
    """Your held task of this kind, else claim the oldest one you may take (204 when none).
    A ``double`` task comes with your tracks of its query points (``GET
    /api/videos/{video_id}/tracks`` then shows only those)."""
    with db.write() as session:
        task = tasks.claim_next(session, user=user, kind=kind, project_id=project_id)
        if task is None:
            return Response(status_code=204)
        if task.kind == "double":
            double.start(session, media=state.media, task=task, user=user)
        return task_public(tasks.view(session, task=task))


@router.get("/tasks/{task_id}", response_model=TaskPublic)
def get_task(task_id: Id, _: OnTask, db: Db) -> TaskPublic:
    """One task."""
    with db.read() as session:
        return task_public(tasks.view(session, task=tasks.get_task(session, task_id=task_id)))


@router.post("/tasks/{task_id}/heartbeat", response_model=TaskPublic)
def heartbeat(task_id: Id, user: OnTask, db: Db) -> TaskPublic:
    """Extend your lease (and count the time as active)."""
    with db.write() as session:
        task = tasks.heartbeat(session, task_id=task_id, user=user)
        return task_public(tasks.view(session, task=task))


@router.post("/tasks/{task_id}/release", response_model=TaskPublic)
def release(task_id: Id, user: OnTask, db: Db) -> TaskPublic:
    """Give the task back to the queue (its holder, or a lead)."""
    with db.write() as session:
        task = tasks.release(session, task_id=task_id, user=user)
        return task_public(tasks.view(session, task=task))


@router.post("/tasks/{task_id}/complete", response_model=TaskPublic)
def complete(task_id: Id, user: OnTask, db: Db) -> TaskPublic:
    """Finish an objects or points task; 409 says what is still missing."""
    with db.write() as session:
        task = tasks.complete(session, task_id=task_id, user=user)
        return task_public(tasks.view(session, task=task))


@router.post("/tasks/{task_id}/assign", response_model=TaskPublic)
def assign(task_id: Id, body: TaskAssign, _: LeadOnTask, db: Db) -> TaskPublic:
    """Give the task to a user (a fresh lease), or back to the queue with ``user_id: null``."""
    with db.write() as session:
        task = tasks.assign(session, task_id=task_id, user_id=body.user_id)
        return task_public(tasks.view(session, task=task))


@router.get("/projects/{project_id}/tasks", response_model=list[TaskPublic])
def list_tasks(project_id: Id, _: LeadOfProject, db: Db) -> list[TaskPublic]:
    """Every task of the project with state, assignee and why a waiting task waits."""
    with db.write() as session:
        return [task_public(v) for v in tasks.list_tasks(session, project_id=project_id)]
