"""The job system of one process: the dispatcher, and the consumers that run jobs.

Every process that serves or works runs the dispatcher thread: it hands committed job rows
(the outbox, ``server.jobs.outbox``) to their queues, takes running jobs whose worker died
for interrupted (``Runner.reap``), and sends again a queued job whose message was lost (its
queue holds nothing, yet the job still waits, a lease after it was sent), and fails the
videos whose upload a stopped process left unfinished. ``wake`` makes it
dispatch now, after a request committed a job.

Consumers run jobs: ``serve`` has them unless started with ``--no-workers``, and
``tapvid-annotator worker`` is nothing else. Of the ``serve`` processes of one data folder
(``--processes N``) only the one holding ``DATA_DIR/jobs.lock`` (an exclusive ``flock``)
runs consumers, so the model is loaded once; another takes over when it exits (the
operating system releases the lock of a process that dies). Worker processes take no lock:
any number of them, on any machine, may share the queues.
"""

from __future__ import annotations

import fcntl
import logging
import threading
import time
from collections.abc import Callable
from datetime import timedelta
from typing import IO

from huey.consumer import Consumer
from sqlalchemy import select, update

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, utcnow
from server.jobs.engine import Engine
from server.jobs.outbox import QUEUE_OF, QUEUES
from server.jobs.runner import Outcome, Runner
from server.media import MediaStore
from server.services.videos import fail_unfinished_uploads, unfinished_uploads

log = logging.getLogger(__name__)
DISPATCH_BATCH = 500


class Workers:
    """Dispatcher always; consumers of ``queues`` (``concurrency`` threads each, default the
    ``workers`` setting) when ``consume``; ``exclusive``: only while holding jobs.lock."""

    LOCK_RETRY_S = 1.0
    DISPATCH_INTERVAL_S = 1.0

    def __init__(
        self,
        db: Database,
        media: MediaStore,
        settings: Settings,
        *,
        queues: tuple[str, ...] = QUEUES,
        concurrency: int | None = None,
        consume: bool = True,
        exclusive: bool = False,
    ) -> None:
        unknown = sorted(set(queues) - set(QUEUES))
        if unknown:
            raise ValueError(f"unknown queue {unknown[0]!r}; the queues are {', '.join(QUEUES)}")
        self.db, self.settings = db, settings
        self.runner = Runner(db, media, settings)
        self.engine = Engine(settings, self._execute)
        self._queues, self._consume, self._exclusive = queues, consume, exclusive
        self._threads = concurrency if concurrency is not None else settings.workers
        self._consumers: list[Consumer] = []
        self._stop = threading.Event()
        self._wakeup = threading.Event()
        self._background: list[threading.Thread] = []
        self._lock_file: IO[bytes] | None = None
        self._guard = threading.Lock()

    @property
    def consuming(self) -> bool:
        """Whether this process runs jobs now."""
        return bool(self._consumers)

    def start(self) -> None:
        self._spawn(self._dispatch_loop, "job-dispatch")
        if not self._consume:
            return
        if not self._exclusive:
            self._start_consumers()
            return
        self._lock_file = (self.settings.data_dir / "jobs.lock").open("ab")
        if self._try_lock():
            self._start_consumers()
            return
        log.info("another process runs the jobs of this data folder; waiting to take over")
        self._spawn(self._wait_for_lock, "job-lock")

    def wake(self) -> None:
        """Dispatch now (a job was committed)."""
        self._wakeup.set()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop dispatching and consuming; jobs running here go back to the outbox at their
        next progress report (within ``timeout``), to run again elsewhere or after a restart."""
        self._stop.set()
        self.runner.stopping.set()
        self._wakeup.set()
        with self._guard:
            consumers, self._consumers = self._consumers, []
        deadline = time.monotonic() + timeout
        for consumer in consumers:  # all told first, so that they stop together
            consumer.stop_flag.set()
        for consumer in consumers:
            consumer.shutdown_timeout = max(0.0, deadline - time.monotonic())
            consumer.stop(graceful=True)
        for thread in self._background:
            thread.join(max(0.0, deadline - time.monotonic()))
        self.engine.close()
        if self._lock_file is not None:
            self._lock_file.close()  # releases the lock

    # --- consumers ------------------------------------------------------------------------

    def _spawn(self, target: Callable[[], None], name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
        self._background.append(thread)

    def _try_lock(self) -> bool:
        assert self._lock_file is not None
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    def _wait_for_lock(self) -> None:
        while not self._stop.wait(self.LOCK_RETRY_S):
            if self._try_lock():
                self._start_consumers()
                return

    def _start_consumers(self) -> None:
        with self._guard:
            if self._stop.is_set():
                return
            self._consumers = self.engine.consumers(self._queues, self._threads)
            for consumer in self._consumers:
                consumer.start()
        log.info("running jobs of the queues %s", ", ".join(self._queues))

    def _execute(self, job_id: int, may_retry: bool) -> Outcome:
        outcome = self.runner.run(job_id, may_retry=may_retry)
        self.wake()  # the job may have queued others (an ingest queues its flow)
        return outcome

    # --- the dispatcher -------------------------------------------------------------------

    def _dispatch_loop(self) -> None:
        last_reap = 0.0
        while not self._stop.is_set():
            try:
                self.dispatch()
                if time.monotonic() - last_reap >= self.runner.heartbeat_s:
                    last_reap = time.monotonic()
                    self.runner.reap()
                    self.resend_lost()
                    self.fail_unfinished_uploads()
            except Exception:  # the database or the queue away for a moment: try again
                log.exception("could not dispatch jobs")
            self._wakeup.wait(self.DISPATCH_INTERVAL_S)
            self._wakeup.clear()

    def dispatch(self) -> int:
        """Hand the committed, unsent jobs to their queues; return how many."""
        with self.db.read() as session:
            rows = session.execute(
                select(Job.id, Job.kind)
                .where(Job.status == "queued", Job.sent_at.is_(None))
                .order_by(Job.id)
                .limit(DISPATCH_BATCH)
            ).all()
        if not rows:
            return 0
        for row in rows:  # sent before marked: a crash in between sends it again (harmless)
            self.engine.send(row.kind, row.id)
        with self.db.write() as session:
            session.execute(
                update(Job)
                .where(Job.id.in_([row.id for row in rows]), Job.sent_at.is_(None))
                .values(sent_at=utcnow())
            )
            session.commit()
        return len(rows)

    def fail_unfinished_uploads(self) -> int:
        """Fail the videos whose upload a stopped process left unfinished
        (``services.videos.unfinished_uploads``); return how many."""
        with self.db.read() as session:
            lost = unfinished_uploads(session)
        if not lost:
            return 0
        with self.db.write() as session:
            failed = fail_unfinished_uploads(session, lost)
            session.commit()
        log.warning("%d video(s) failed: their upload did not finish", failed)
        return failed

    def resend_lost(self) -> int:
        """Put back in the outbox the jobs sent a lease ago or more that still wait, where
        their queue holds nothing (its message was lost: Redis restarted, say)."""
        cutoff = utcnow() - timedelta(seconds=self.settings.job_lease_s)
        empty = [queue for queue in QUEUES if self.engine.waiting(queue) == 0]
        kinds = [kind for kind, queue in QUEUE_OF.items() if queue in empty]
        lost_now = (Job.status == "queued") & (Job.sent_at < cutoff) & Job.kind.in_(kinds)
        with self.db.read() as session:
            if not kinds or session.scalar(select(Job.id).where(lost_now).limit(1)) is None:
                return 0
        with self.db.write() as session:
            lost = session.execute(update(Job).where(lost_now).values(sent_at=None)).rowcount
            session.commit()
        if lost:
            log.warning("%d queued job(s) had lost their message; sending again", lost)
        return lost
