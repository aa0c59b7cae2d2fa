"""Storing, claiming and finishing jobs, and picking up those a crash interrupted.

Claiming is a compare-and-set on ``status`` (``queued -> running``), which is safe with any
number of workers on SQLite and on PostgreSQL.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, utcnow
from server.media import MediaStore

log = logging.getLogger(__name__)
MAX_ATTEMPTS = 3


@dataclass
class JobContext:
    """What a running job may use; ``progress`` persists its progress (at most ~4 times/s)."""

    db: Database
    media: MediaStore
    settings: Settings
    job_id: int = 0
    listener: Callable[[float], None] | None = None
    _last: float = field(default=0.0, repr=False)

    def progress(self, fraction: float, *, force: bool = False) -> None:
        if self.listener is not None:
            self.listener(fraction)
        now = time.monotonic()
        if not force and now - self._last < 0.25:
            return
        self._last = now
        with self.db.write() as session:
            session.execute(
                update(Job).where(Job.id == self.job_id).values(progress=float(fraction))
            )
            session.commit()


@dataclass(frozen=True)
class JobKind:
    """``run`` does the work; ``on_failed`` records a final failure in the domain tables.
    ``one_at_a_time``: a process runs one job of such kinds at a time (they share one model
    and its lock), so they never take every worker thread from the other kinds."""

    run: Callable[[JobContext, dict[str, Any]], None]
    on_failed: Callable[[JobContext, dict[str, Any], str], None]
    one_at_a_time: bool = False


KINDS: dict[str, JobKind] = {}


def register(name: str, kind: JobKind) -> None:
    KINDS[name] = kind


def enqueue(session: Session, kind: str, payload: dict[str, Any]) -> Job:
    """Add a job in the caller's transaction (so it exists exactly when its subject does)."""
    if kind not in KINDS:
        raise ValueError(f"unknown job kind {kind!r}")
    job = Job(kind=kind, payload=payload, status="queued")
    session.add(job)
    session.flush()
    return job


def claim(db: Database, job_id: int) -> bool:
    """Mark one queued job running; False when another worker has it already."""
    with db.write() as session:
        claimed = session.execute(
            update(Job)
            .where(Job.id == job_id, Job.status == "queued")
            .values(status="running", attempts=Job.attempts + 1, started_at=utcnow())
        ).rowcount
        session.commit()
    return claimed == 1


def claim_next(db: Database, skip: frozenset[str] = frozenset()) -> tuple[int, str] | None:
    """Mark the oldest queued job whose kind is not in ``skip`` running; return its id and
    kind, or None when there is none."""
    for _ in range(5):
        with db.read() as session:
            row = session.execute(
                select(Job.id, Job.kind)
                .where(Job.status == "queued", Job.kind.not_in(skip))
                .order_by(Job.id)
                .limit(1)
            ).first()
        if row is None:
            return None
        if claim(db, row.id):
            return row.id, row.kind
    return None


def run_job(context: JobContext, job_id: int) -> None:
    """Run a claimed job to ``done`` or ``failed``; never raises."""
    with context.db.read() as session:
        job = session.get(Job, job_id)
        assert job is not None
        kind, payload = KINDS.get(job.kind), dict(job.payload)
        name = job.kind
    context.job_id = job_id
    try:
        if kind is None:
            raise RuntimeError(f"no handler for job kind {name!r}")
        kind.run(context, payload)
    except Exception as exc:  # the job's failure is data, not a crash of the worker
        message = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        log.warning("job %s (%s) failed: %s\n%s", job_id, name, message, traceback.format_exc())
        if kind is not None:
            kind.on_failed(context, payload, message)
        _finish(context.db, job_id, "failed", message)
    else:
        _finish(context.db, job_id, "done", None)


def _finish(db: Database, job_id: int, status: str, error: str | None) -> None:
    with db.write() as session:
        values: dict[str, Any] = {"status": status, "error": error, "finished_at": utcnow()}
        if status == "done":
            values["progress"] = 1.0
        session.execute(update(Job).where(Job.id == job_id).values(**values))
        session.commit()


def recover_interrupted(context: JobContext) -> int:
    """Requeue jobs left ``running`` by a crash; fail those interrupted ``MAX_ATTEMPTS`` times.

    Only for the embedded mode, where this process is the only worker. Returns the count.
    """
    with context.db.write() as session:
        jobs = session.scalars(select(Job).where(Job.status == "running")).all()
        given_up = []
        for job in jobs:
            if job.attempts >= MAX_ATTEMPTS:
                job.status, job.finished_at = "failed", utcnow()
                job.error = f"interrupted {job.attempts} times; giving up"
                given_up.append((job.kind, dict(job.payload), job.error))
            else:
                job.status, job.progress = "queued", 0.0
        session.commit()
    for kind_name, payload, error in given_up:
        if kind_name in KINDS:
            KINDS[kind_name].on_failed(context, payload, error)
    return len(jobs)
