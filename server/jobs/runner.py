"""One run of one job in this process, and the lease that finds runs whose worker died.

``Runner.run(job_id)`` claims the job (a compare-and-set ``queued -> running`` that counts
the attempt, so any number of workers on any machine may be handed the same job and only
one runs it), runs its kind's body (``server.jobs.registry``) and records the outcome:

- ``done``; or ``failed``, after the kind's ``on_failed`` has undone what it must;
- ``retry``: a transient failure (the database or a connection went away) with attempts
  left: the row goes back to ``queued`` and the engine runs it again after a back-off;
- ``interrupted``: this process is stopping: the row goes back to the outbox (not counted);
- ``lost``: the row was taken over meanwhile (see the lease below): nothing is written.

The lease: while a job runs here, a thread stamps its ``heartbeat_at`` every sixth of the
``job_lease_s`` setting. ``reap`` (run by every dispatcher) takes a running job whose stamp
is older than the lease, and that does not run in this process, for interrupted: its worker
died (killed, its machine gone). It runs again, or fails once ``MAX_ATTEMPTS`` runs have
started. A run taken over although its worker lives stops at its next progress report.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Callable
from datetime import timedelta
from typing import Any, Literal

from sqlalchemy import select, update
from sqlalchemy.exc import InterfaceError, OperationalError

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, utcnow
from server.jobs.context import JobContext, JobInterrupted, JobLost
from server.jobs.registry import KINDS, MAX_ATTEMPTS, JobKind
from server.media import MediaStore

log = logging.getLogger(__name__)
Outcome = Literal["skipped", "done", "failed", "retry", "interrupted", "lost"]
# Failures that say nothing about the job itself: running it again later may succeed.
TRANSIENT = (OperationalError, InterfaceError, ConnectionError, TimeoutError)


class Runner:
    """Runs jobs in this process and keeps their lease; ``stopping`` stops them."""

    def __init__(self, db: Database, media: MediaStore, settings: Settings) -> None:
        self.db, self.media, self.settings = db, media, settings
        self.stopping = threading.Event()
        self.time_limits = {name: kind.time_limit_s for name, kind in KINDS.items()}
        self._running: set[int] = set()
        self._guard = threading.Lock()
        self._heartbeat: threading.Thread | None = None

    def run(
        self,
        job_id: int,
        *,
        may_retry: bool = False,
        listener: Callable[[float], None] | None = None,
    ) -> Outcome:
        """Claim and run the job; ``skipped`` when it is not (or no longer) queued.
        ``may_retry``: the caller runs it again on ``retry`` (else a failure is final);
        ``listener(fraction)`` sees every progress report."""
        claimed = self._claim(job_id)
        if claimed is None:
            return "skipped"
        name, payload, attempt = claimed
        kind = KINDS.get(name)
        context = JobContext(
            self.db,
            self.media,
            self.settings,
            job_id=job_id,
            attempt=attempt,
            time_limit_s=self.time_limits.get(name, float("inf")),
            stopping=self.stopping,
            listener=listener,
        )
        self._track(job_id)
        try:
            return self._run(name, kind, context, payload, may_retry)
        finally:
            with self._guard:
                self._running.discard(job_id)

    def _run(
        self,
        name: str,
        kind: JobKind | None,
        context: JobContext,
        payload: dict[str, Any],
        may_retry: bool,
    ) -> Outcome:
        try:
            if kind is None:
                raise RuntimeError(f"no handler for job kind {name!r}")
            kind.run(context, payload)
        except (JobInterrupted, KeyboardInterrupt) as exc:
            self._set(context, status="queued", sent_at=None, attempts=Job.attempts - 1)
            if isinstance(exc, KeyboardInterrupt):  # a command line run cut off by Ctrl-C
                raise
            return "interrupted"
        except JobLost:
            log.warning("job %s (%s) was taken over by another run", context.job_id, name)
            return "lost"
        except Exception as exc:  # the job's failure is data, not a crash of the worker
            message = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
            if may_retry and isinstance(exc, TRANSIENT) and context.attempt < MAX_ATTEMPTS:
                log.warning("job %s (%s) will run again: %s", context.job_id, name, message)
                self._set(context, status="queued", error=message)
                return "retry"
            log.warning(
                "job %s (%s) failed: %s\n%s",
                context.job_id,
                name,
                message,
                traceback.format_exc(),
            )
            if kind is not None:
                self._on_failed(kind, context, payload, message)
            self._set(context, status="failed", error=message, finished_at=utcnow())
            return "failed"
        self._set(context, status="done", progress=1.0, error=None, finished_at=utcnow())
        return "done"

    def _claim(self, job_id: int) -> tuple[str, dict[str, Any], int] | None:
        now = utcnow()
        with self.db.write() as session:
            claimed = session.execute(
                update(Job)
                .where(Job.id == job_id, Job.status == "queued")
                .values(
                    status="running", attempts=Job.attempts + 1, started_at=now, heartbeat_at=now
                )
            ).rowcount
            if claimed != 1:
                session.rollback()
                return None
            row = session.execute(
                select(Job.kind, Job.payload, Job.attempts).where(Job.id == job_id)
            ).one()
            session.commit()
        return row.kind, dict(row.payload), row.attempts

    def _set(self, context: JobContext, **values: Any) -> None:
        """Update the job's row while it is still this run's."""
        with self.db.write() as session:
            session.execute(update(Job).where(context.this_run()).values(**values))
            session.commit()

    @staticmethod
    def _on_failed(kind: JobKind, context: JobContext, payload: dict[str, Any], error: str) -> None:
        try:
            kind.on_failed(context, payload, error)
        except Exception:
            log.exception("job %s: undoing after its failure failed", context.job_id)

    # --- the lease ------------------------------------------------------------------------

    @property
    def heartbeat_s(self) -> float:
        return self.settings.job_lease_s / 6

    def _track(self, job_id: int) -> None:
        with self._guard:
            self._running.add(job_id)
            if self._heartbeat is None:
                self._heartbeat = threading.Thread(
                    target=self._beat, name="job-heartbeat", daemon=True
                )
                self._heartbeat.start()

    def _beat(self) -> None:
        """Stamp the jobs running here until there are none (then the thread ends)."""
        while True:
            time.sleep(self.heartbeat_s)
            with self._guard:
                running = list(self._running)
                if not running:
                    self._heartbeat = None
                    return
            try:
                with self.db.write() as session:
                    session.execute(
                        update(Job)
                        .where(Job.id.in_(running), Job.status == "running")
                        .values(heartbeat_at=utcnow())
                    )
                    session.commit()
            except Exception:  # the database away for a moment: the next beat may reach it
                log.exception("could not stamp the heartbeat of jobs %s", running)

    def reap(self) -> int:
        """Run again (or fail) the running jobs whose worker died; return how many."""
        cutoff = utcnow() - timedelta(seconds=self.settings.job_lease_s)
        stale = (Job.status == "running") & (
            Job.heartbeat_at.is_(None) | (Job.heartbeat_at < cutoff)
        )
        with self.db.read() as session:
            rows = session.execute(select(Job.id, Job.kind, Job.payload, Job.attempts).where(stale))
            rows = rows.all()
        reaped = 0
        for row in rows:
            with self._guard:
                if row.id in self._running:  # here, merely slow to stamp: not dead
                    continue
            given_up = row.attempts >= MAX_ATTEMPTS
            error = f"interrupted {row.attempts} times; giving up" if given_up else None
            values: dict[str, Any] = (
                {"status": "failed", "error": error, "finished_at": utcnow()}
                if given_up
                else {"status": "queued", "sent_at": None, "progress": 0.0}
            )
            with self.db.write() as session:
                found = session.execute(
                    update(Job)
                    .where(stale, Job.id == row.id, Job.attempts == row.attempts)
                    .values(**values)
                ).rowcount
                session.commit()
            if found != 1:  # another dispatcher was first
                continue
            reaped += 1
            log.warning("job %s (%s) lost its worker; %s", row.id, row.kind, error or "requeued")
            kind = KINDS.get(row.kind)
            if given_up and kind is not None:
                context = JobContext(
                    self.db, self.media, self.settings, job_id=row.id, attempt=row.attempts
                )
                self._on_failed(kind, context, dict(row.payload), error or "")
        return reaped
