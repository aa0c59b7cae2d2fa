"""A pre-label job cut off by a crash is picked up at the next start and stores its
suggestions once; one interrupted too often fails, saying so, and stores none."""

from __future__ import annotations

import time
from pathlib import Path

from sqlalchemy import func, select

from server.config import Settings
from server.db.models import Job, Suggestion
from server.jobs.registry import MAX_ATTEMPTS
from tests.live import LiveServer
from tests.media_samples import make_frames, write_png_zip


def test_an_interrupted_prelabel_job_runs_again_after_a_restart(
    settings: Settings, tmp_path: Path
) -> None:
    queries = [{"t": 0, "x": 10.0, "y": 10.0, "object_id": None}]
    with LiveServer(settings) as first:
        first.seed()
        upload = first.upload(write_png_zip(make_frames(8, 48, 64), tmp_path / "clip.zip"))
        video = first.wait_video(upload.json()["id"])
        assert video["status"] == "ready", video
        with first.db.write() as session:  # what a crash mid-job leaves: jobs left running
            for attempts in (1, MAX_ATTEMPTS):
                payload = {"video_id": video["id"], "user_id": None, "queries": queries}
                session.add(
                    Job(kind="prelabel", payload=payload, status="running", attempts=attempts)
                )
            session.commit()
        tokens = dict(first.tokens)
    with LiveServer(settings) as again:  # the restart: recovery requeues or gives up
        again.tokens = tokens
        deadline = time.monotonic() + 120
        while True:
            with again.db.read() as session:
                jobs = list(
                    session.scalars(select(Job).where(Job.kind == "prelabel").order_by(Job.id))
                )
                statuses = [j.status for j in jobs]
                if statuses == ["done", "failed"] or time.monotonic() > deadline:
                    break
            time.sleep(0.1)
        assert statuses == ["done", "failed"], statuses
        assert "interrupted" in (jobs[1].error or "")
        with again.db.read() as session:
            stored = list(session.scalars(select(Suggestion)))
            assert [s.job_id for s in stored] == [jobs[0].id]
            assert session.scalar(select(func.count()).select_from(Suggestion)) == 1
        with again.client("annotator") as client:
            listed = client.get(f"/api/videos/{video['id']}/suggestions").json()
        assert [s["query"] for s in listed] == [{"t": 0, "x": 10.0, "y": 10.0}]
