"""The job engine: Huey, one queue per kind of work, on a SQLite file or on Redis.

``TAPVID_QUEUE_URL`` unset (embedded): Huey's SQLite storage in ``DATA_DIR/queue.sqlite3``,
consumed by ``serve`` itself. ``redis://HOST:PORT/DB``: Huey's Redis storage, consumed by
``tapvid-annotator worker`` processes on any machine (and by ``serve`` unless it is started
with ``--no-workers``). The queues are those of ``server.jobs.outbox.QUEUES``, named
``<queue_name>-<queue>``, each with its own worker threads.

A message carries a job id only: the job's state is its row (``server.jobs.runner``), so a
message handed out twice runs the job once. Huey brings the worker threads, the scheduling
of retries with back-off (``retries``, ``retry_delay``, ``retry_backoff``) and the transport.
"""

from __future__ import annotations

from collections.abc import Callable
from urllib.parse import urlparse

from huey import RedisHuey, SqliteHuey
from huey.api import Huey, Task
from huey.consumer import Consumer

from server.config import Settings
from server.jobs.outbox import QUEUE_OF, QUEUES
from server.jobs.registry import MAX_ATTEMPTS, RETRY_BACKOFF, RETRY_DELAY_S

IDLE_POLL_S = 0.2  # longest wait of an idle worker thread before it looks at a SQLite queue
Execute = Callable[[int, bool], str]  # (job id, may retry) -> the run's outcome


class RunAgain(Exception):
    """Raised to Huey by a task whose job failed transiently: Huey runs it again after its
    back-off (the row says ``queued`` meanwhile)."""


class _Consumer(Consumer):
    """Huey's consumer without its signal handlers: the process's own (uvicorn's, or those of
    the ``worker`` command) decide when it stops."""

    def _set_signal_handlers(self) -> None:
        pass


def check_queue_url(url: str) -> None:
    """Refuse a ``TAPVID_QUEUE_URL`` that is neither empty nor ``redis://HOST:PORT/DB``."""
    if url and urlparse(url).scheme not in ("redis", "rediss"):
        raise ValueError(
            f"TAPVID_QUEUE_URL must be empty (embedded) or redis://HOST:PORT/DB, got {url!r}"
        )


class Engine:
    """The queues of one process: ``send`` hands a job to its kind's queue, ``consumers``
    makes the worker threads that run jobs from queues (through ``execute``)."""

    def __init__(self, settings: Settings, execute: Execute) -> None:
        check_queue_url(settings.queue_url)
        self.embedded = not settings.queue_url
        self.hueys: dict[str, Huey] = {
            queue: _huey(settings, f"{settings.queue_name}-{queue}") for queue in QUEUES
        }
        self._tasks = {
            kind: self.hueys[queue].task(
                name=kind,
                context=True,
                retries=MAX_ATTEMPTS - 1,
                retry_delay=RETRY_DELAY_S,
                retry_backoff=RETRY_BACKOFF,
            )(_task_body(execute))
            for kind, queue in QUEUE_OF.items()
        }

    def send(self, kind: str, job_id: int) -> None:
        self.hueys[QUEUE_OF[kind]].enqueue(self._tasks[kind].s(job_id))

    def waiting(self, queue: str) -> int:
        """Messages in the queue, or scheduled for a retry."""
        huey = self.hueys[queue]
        return huey.pending_count() + huey.scheduled_count()

    def consumers(self, queues: tuple[str, ...], threads: int) -> list[Consumer]:
        """Consumers (not started) of ``queues``, ``threads`` worker threads each; the model
        queue gets one, as its jobs share one model and run one at a time anyway."""
        return [
            _Consumer(
                self.hueys[queue],
                workers=1 if queue == "model" else max(1, threads),
                periodic=False,
                max_delay=IDLE_POLL_S,
                check_worker_health=False,
            )
            for queue in queues
        ]

    def close(self) -> None:
        for huey in self.hueys.values():
            huey.storage.close()


def _huey(settings: Settings, name: str) -> Huey:
    if settings.queue_url:
        return RedisHuey(name, results=False, url=settings.queue_url)
    path = settings.data_dir / "queue.sqlite3"
    return SqliteHuey(name, results=False, filename=str(path))


def _task_body(execute: Execute) -> Callable[..., None]:
    def run_job(job_id: int, task: Task) -> None:
        if execute(job_id, task.retries > 0) == "retry":
            raise RunAgain(f"job {job_id} failed transiently; it runs again after a back-off")

    return run_job
