"""The job workers: of several serving processes on one data folder only the holder of
``jobs.lock`` runs jobs and another takes over when it stops; ``serve --processes N`` serves
the whole API."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select

from server.app import open_storage
from server.config import Settings
from server.db.models import Job
from server.jobs.outbox import enqueue
from server.jobs.worker import Workers
from tests.media_samples import make_frames, write_png_zip
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
)


def _job_status(settings: Settings, job_id: int) -> str:
    db, _ = open_storage(settings)
    try:
        with db.read() as session:
            return session.scalar(select(Job.status).where(Job.id == job_id)) or ""
    finally:
        db.dispose()


def test_one_process_runs_the_jobs_and_another_takes_over(settings: Settings) -> None:
    db, media = open_storage(settings)
    first = Workers(db, media, settings, exclusive=True)
    second = Workers(db, media, settings, exclusive=True)
    second.LOCK_RETRY_S = 0.05
    first.start()
    second.start()  # the lock is taken: it waits
    try:
        assert first.consuming and not second.consuming  # no workers of its own
        first.stop()
        with db.write() as session:  # a job for a video that does not exist: it fails fast
            job = enqueue(session, "flow", {"video_id": 12345})
            session.commit()
        second.wake()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and _job_status(settings, job.id) == "queued":
            time.sleep(0.05)
        assert _job_status(settings, job.id) in ("done", "failed")  # run by the second
    finally:
        second.stop()
        db.dispose()


def test_serve_with_two_processes(database_url: str, tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    env = cli_env(database_url, TAPVID_FLOW_ENGINE="off")
    port = free_port()
    serve = [*CLI, "serve", "--data-dir", str(data_dir), "--port", str(port), "--processes", "2"]
    if database_url.startswith("sqlite"):
        refused = subprocess.run(serve, env=env, capture_output=True, text=True, timeout=60)
        assert refused.returncode != 0 and "needs PostgreSQL" in refused.stderr
        return
    add_lead_and_project(env, data_dir)
    server = start_server(serve, env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        children = Path(f"/proc/{server.pid}/task/{server.pid}/children").read_text().split()
        commands = [Path(f"/proc/{pid}/cmdline").read_bytes() for pid in children]
        assert sum(b"spawn_main" in command for command in commands) == 2  # + a resource tracker
        headers = lead_headers(url)
        upload = write_png_zip(make_frames(6, 32, 48), tmp_path / "f.zip")
        with upload.open("rb") as handle:
            response = httpx.post(
                f"{url}/api/projects/1/videos", headers=headers, files={"file": ("f.zip", handle)}
            )
        assert response.status_code == 202, response.text
        video_id = response.json()["id"]
        deadline = time.monotonic() + 60
        while (video := httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json())[
            "status"
        ] not in ("ready", "failed"):
            assert time.monotonic() < deadline, video
            time.sleep(0.1)
        assert video["status"] == "ready" and video["n_frames"] == 6
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(30)
    settings = Settings.from_env(env={}, data_dir=data_dir, database_url=database_url)
    db, _ = open_storage(settings)
    with db.read() as session:  # run once, by one process
        assert session.scalar(select(Job.attempts).where(Job.kind == "ingest")) == 1
    db.dispose()


@pytest.mark.parametrize("processes", ["0", "-1"])
def test_serve_refuses_fewer_than_one_process(processes: str, tmp_path: Path) -> None:
    result = subprocess.run(
        [*CLI, "serve", "--data-dir", str(tmp_path), "--processes", processes],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode != 0 and "at least 1" in result.stderr
