"""In-process worker threads for the embedded mode."""

from __future__ import annotations

import logging
import threading

from server.jobs.queue import JobContext, claim_next, recover_interrupted, run_job

log = logging.getLogger(__name__)


class InProcessWorkers:
    """``n`` threads that claim and run queued jobs until ``stop``; ``wake`` after enqueueing."""

    def __init__(self, context: JobContext, n: int) -> None:
        self._context = context
        self._n = n
        self._stop = threading.Event()
        self._wakeup = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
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
        for thread in self._threads:
            thread.join(timeout)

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
