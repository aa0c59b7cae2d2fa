"""In-process worker threads for the embedded mode.

Of the processes serving one data folder (``serve --processes N``), only the one holding the
folder's ``jobs.lock`` (an exclusive ``flock``) runs jobs: it alone may requeue jobs it finds
``running``, since their process is gone. The others wait for the lock and take over if its
holder exits; the operating system releases the lock of a process that dies.
"""

from __future__ import annotations

import fcntl
import logging
import threading
from typing import IO

from server.jobs.queue import JobContext, claim_next, recover_interrupted, run_job

log = logging.getLogger(__name__)


class InProcessWorkers:
    """``n`` threads that claim and run queued jobs until ``stop``; ``wake`` after enqueueing."""

    LOCK_RETRY_S = 1.0

    def __init__(self, context: JobContext, n: int) -> None:
        self._context = context
        self._n = n
        self._stop = threading.Event()
        self._wakeup = threading.Event()
        self._threads: list[threading.Thread] = []
        self._lock_file: IO[bytes] | None = None

    def start(self) -> None:
        """Start the workers now if this process gets the job lock, else once it does."""
        self._lock_file = (self._context.settings.data_dir / "jobs.lock").open("ab")
        if self._try_lock():
            self._run_workers()
            return
        log.info("another process runs the jobs of this data folder; waiting to take over")
        waiter = threading.Thread(target=self._wait_for_lock, name="job-lock", daemon=True)
        waiter.start()
        self._threads.append(waiter)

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
                self._run_workers()
                return

    def _run_workers(self) -> None:
        recovered = recover_interrupted(self._context)
        if recovered:
            log.info("picked up %d interrupted job(s)", recovered)
        for i in range(self._n):
            thread = threading.Thread(target=self._loop, name=f"job-worker-{i}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def wake(self) -> None:
        self._wakeup.set()

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self._wakeup.set()
        for thread in list(self._threads):
            thread.join(timeout)
        if self._lock_file is not None:
            self._lock_file.close()  # releases the lock

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                job_id = claim_next(self._context.db)
            except Exception:  # a database hiccup must not kill the worker
                log.exception("could not claim a job")
                job_id = None
            if job_id is None:
                self._wakeup.wait(0.5)
                self._wakeup.clear()
                continue
            context = JobContext(self._context.db, self._context.media, self._context.settings)
            run_job(context, job_id)
