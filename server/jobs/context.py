"""What a running job body may use: storage, settings, and ``progress``, its one check-in.

A body calls ``context.progress`` often (a quarter of a second of work at most between
calls, as every body here does). Each call stores the progress (at most ~4 times a second)
and is where the job stops when it must: past its time limit (``JobTimedOut``), when its
process shuts down (``JobInterrupted``: the job goes back to its queue) or when it is no
longer this run's (``JobLost``: its worker was taken for dead and another run has it).
A body whose last transaction records its result calls ``context.finish(session)`` in it,
so that result and ``done`` commit together and a re-run never stores it twice.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from sqlalchemy import update
from sqlalchemy.orm import Session

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, utcnow
from server.media import MediaStore


class JobTimedOut(Exception):
    """The job ran past its kind's time limit; it fails, saying so."""

    def __init__(self, limit_s: float) -> None:
        self.message = f"the job ran past its time limit of {limit_s:g} s"
        super().__init__(self.message)


class JobInterrupted(Exception):
    """This process is shutting down; the job goes back to its queue to run again."""


class JobLost(Exception):
    """The job's row no longer belongs to this run (another run took it over)."""


@dataclass
class JobContext:
    """One run of one job (``attempt`` is its ``jobs.attempts`` at the claim)."""

    db: Database
    media: MediaStore
    settings: Settings
    job_id: int
    attempt: int
    time_limit_s: float = float("inf")
    stopping: threading.Event = field(default_factory=threading.Event)
    listener: Callable[[float], None] | None = None
    _started: float = field(default_factory=time.monotonic, repr=False)
    _last: float = field(default=0.0, repr=False)

    def this_run(self) -> object:
        """The SQL condition that the job's row is still this run's."""
        return (Job.id == self.job_id) & (Job.status == "running") & (Job.attempts == self.attempt)

    def check(self) -> None:
        """Raise when the job must stop now (see the module's docstring)."""
        if time.monotonic() - self._started > self.time_limit_s:
            raise JobTimedOut(self.time_limit_s)
        if self.stopping.is_set():
            raise JobInterrupted

    def progress(self, fraction: float, *, force: bool = False) -> None:
        if self.listener is not None:
            self.listener(fraction)
        self.check()
        now = time.monotonic()
        if not force and now - self._last < 0.25:
            return
        self._last = now
        with self.db.write() as session:
            found = session.execute(
                update(Job)
                .where(self.this_run())
                .values(progress=float(fraction), heartbeat_at=utcnow())
            )
            session.commit()
        if found.rowcount != 1:
            raise JobLost

    def finish(self, session: Session) -> None:
        """Mark the job ``done`` in ``session``, the body's last transaction."""
        found = session.execute(
            update(Job)
            .where(self.this_run())
            .values(status="done", progress=1.0, error=None, finished_at=utcnow())
        )
        if found.rowcount != 1:
            raise JobLost
