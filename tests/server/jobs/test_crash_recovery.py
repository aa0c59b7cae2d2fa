"""SIGKILL the real server process in the middle of an ingest, restart it, and check that the
video ends ``ready`` (the job is picked up again) with a consistent database and store."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import httpx
from sqlalchemy import select

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, Video
from tests.media_samples import write_long_video
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
)


def test_sigkill_during_ingest_then_restart(database_url: str, tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    env = cli_env(database_url, TAPVID_JOB_LEASE_S="3")  # the dead run is seen in 3 s
    add_lead_and_project(env, data_dir)
    source = write_long_video(tmp_path / "long.mp4")
    port = free_port()
    serve = [*CLI, "serve", "--data-dir", str(data_dir), "--port", str(port)]
    server = start_server(serve, env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        headers = lead_headers(url)
        with source.open("rb") as handle:
            response = httpx.post(
                f"{url}/api/projects/1/videos",
                headers=headers,
                files={"file": ("long.mp4", handle)},
                timeout=60,
            )
        assert response.status_code == 202, response.text
        video_id = response.json()["id"]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until decoding is under way
            video = httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json()
            if video["status"] == "processing" and video["progress"] > 0:
                break
            assert video["status"] in ("queued", "processing"), video
            time.sleep(0.02)
        else:
            raise AssertionError("ingest never started")
        os.kill(server.pid, signal.SIGKILL)
        server.wait(10)
    finally:
        if server.poll() is None:
            server.kill()

    settings = Settings.from_env(env={}, data_dir=data_dir, database_url=database_url)
    db = Database(settings.sqlalchemy_url)
    with db.read() as session:  # the crash left the job running and the video processing
        assert session.scalar(select(Job.status)) == "running"
        assert session.scalar(select(Video.status)) == "processing"
    frames = settings.media_root / "videos" / str(video_id)
    assert (frames / "frames.partial").exists() and not (frames / "frames").exists()

    server = start_server(serve, env, port)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            video = httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json()
            if video["status"] in ("ready", "failed"):
                break
            time.sleep(0.1)
        assert video["status"] == "ready", video
        assert video["n_frames"] == 400 and (video["width"], video["height"]) == (640, 480)
        last = httpx.get(f"{url}/api/videos/{video_id}/frames/399", headers=headers)
        assert last.status_code == 200
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(20)
    with db.read() as session:
        job = session.scalars(select(Job).where(Job.kind == "ingest")).one()  # then: flow
        assert (job.status, job.attempts, job.error) == ("done", 2, None)
    assert len(list((frames / "frames").glob("*.jpg"))) == 400
    assert not (frames / "frames.partial").exists()
    assert list((settings.media_root / "uploads").iterdir()) == []
    db.dispose()
