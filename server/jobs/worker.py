"""In-process worker threads for the embedded mode.

Of the processes serving one data folder (``serve --processes N``), only the one holding the
folder's ``jobs.lock`` (an exclusive ``flock``) runs jobs: it alone may requeue jobs it finds
``running``, since their process is gone. The others wait for the lock and take over if its
holder exits; the operating system releases the lock of a process that dies. Within the
process, jobs of ``one_at_a_time`` kinds (TAP-Net's, sharing one model) run one at a time and
the other threads take the other kinds meanwhile.
"""

from __future__ import annotations

import fcntl
import logging
import threading
from typing import IO

from server.jobs.queue import KINDS, JobContext, claim_next, recover_interrupted, run_job

log = logging.getLogger(__name__)


def _one_at_a_time() -> frozenset[str]:
    return frozenset(name for name, kind in KINDS.items() if kind.one_at_a_time)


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
        self._claiming = threading.Lock()
        self._one_running = False  # a one-at-a-time job (see JobKind) runs in this process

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

    def _claim(self) -> tuple[int, str] | None:
        """The next job, skipping one-at-a-time kinds while one of them runs here."""
        with self._claiming:
            one_at_a_time = _one_at_a_time()
            skip = one_at_a_time if self._one_running else frozenset()
            claimed = claim_next(self._context.db, skip)
            if claimed is not None and claimed[1] in one_at_a_time:
                self._one_running = True
            return claimed

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                claimed = self._claim()
            except Exception:  # a database hiccup must not kill the worker
                log.exception("could not claim a job")
                claimed = None
            if claimed is None:
                self._wakeup.wait(0.5)
                self._wakeup.clear()
                continue
            job_id, kind = claimed
            context = JobContext(self._context.db, self._context.media, self._context.settings)
            try:
                run_job(context, job_id)
            finally:
                if kind in _one_at_a_time():
                    with self._claiming:
                        self._one_running = False
