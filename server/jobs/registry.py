"""The job kinds, listed once: what each runs, what its final failure undoes, its time limit.

An explicit table rather than registration by import side effect: importing this module is
what makes the bodies known, and nothing imports it but the code that runs jobs
(``server.jobs.runner``). Services enqueue by name through ``server.jobs.outbox``, which
names the kinds and their queues and imports no body.

Every body is idempotent: killed and run again it stores the same result once (ingest and
pre-label and accept record their result and ``done`` in one transaction; flow and export start over
and replace what they wrote; an import's stored summary short-cuts a re-run; a score is
unique per revision).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from server.jobs.context import JobContext
from server.jobs.dataset_jobs import fail_export, fail_import, run_export, run_import
from server.jobs.media_jobs import fail_flow, fail_ingest, run_flow, run_ingest
from server.jobs.outbox import QUEUE_OF
from server.jobs.prelabel_jobs import fail_accept, fail_prelabel, run_accept, run_prelabel
from server.jobs.score_jobs import fail_score, run_score

HOUR = 3600.0
MAX_ATTEMPTS = 3  # runs of one job, counting retries and runs cut off by a dead worker
RETRY_DELAY_S = 2.0  # before the first retry of a transient failure; then times BACKOFF
RETRY_BACKOFF = 3.0


@dataclass(frozen=True)
class JobKind:
    """``run`` does the work; ``on_failed`` records a final failure in the domain tables;
    a run past ``time_limit_s`` fails at its next progress report."""

    run: Callable[[JobContext, dict[str, Any]], None]
    on_failed: Callable[[JobContext, dict[str, Any], str], None]
    time_limit_s: float


KINDS: dict[str, JobKind] = {
    "ingest": JobKind(run_ingest, fail_ingest, time_limit_s=2 * HOUR),
    "flow": JobKind(run_flow, fail_flow, time_limit_s=12 * HOUR),
    "export": JobKind(run_export, fail_export, time_limit_s=12 * HOUR),
    "import": JobKind(run_import, fail_import, time_limit_s=12 * HOUR),
    "prelabel": JobKind(run_prelabel, fail_prelabel, time_limit_s=2 * HOUR),
    "score": JobKind(run_score, fail_score, time_limit_s=1 * HOUR),
    "accept": JobKind(run_accept, fail_accept, time_limit_s=2 * HOUR),
}
assert KINDS.keys() == QUEUE_OF.keys(), "every kind has a queue and a body"
