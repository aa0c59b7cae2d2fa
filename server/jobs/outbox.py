"""The outbox: a job is a row of the ``jobs`` table, added in its caller's transaction.

``enqueue`` only writes the row (``status`` ``queued``, ``sent_at`` empty), so a job exists
exactly when the video, export or import it belongs to does. The dispatcher
(``server.jobs.worker``) hands committed rows to the job engine and sets ``sent_at``; a row
that was never handed over (its process died first) is handed over by the next dispatch,
so no job waits forever for a message that was never sent.

This module names the kinds and their queues and imports no job body, so services can
enqueue without importing the bodies (which import services themselves).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from server.db.models import Job

# Queues by kind: a long flow job never holds up an ingest or an export, the model's jobs
# can go to machines with a GPU (``tapvid-annotator worker --queues model``), and a score
# (from the flow and the frames, not the model) never waits behind a pre-label there.
QUEUES = ("ingest", "flow", "export", "import", "score", "model")
QUEUE_OF = {
    "ingest": "ingest",
    "flow": "flow",
    "export": "export",
    "import": "import",
    "prelabel": "model",
    "score": "score",
    "accept": "model",
}


def enqueue(session: Session, kind: str, payload: dict[str, Any]) -> Job:
    """Add a job in the caller's transaction; it is sent to its queue once committed."""
    if kind not in QUEUE_OF:
        raise ValueError(f"unknown job kind {kind!r}")
    job = Job(kind=kind, payload=payload, status="queued")
    session.add(job)
    session.flush()
    return job
