"""The contract of issue 17 with real processes: ``serve --no-workers`` (the API only) and
``tapvid-annotator worker`` processes on PostgreSQL and Redis. A video uploaded over HTTP is
ingested and gets its flow on a worker; a worker SIGKILLed in the middle of an ingest does
not stop the video from finishing on another, and nothing is stored twice."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import redis
from sqlalchemy import func, select

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, Video
from tests.media_samples import make_frames, write_long_video, write_png_zip
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
)
from tests.server.queues import queue_env, redis_queue


@pytest.fixture
def queue() -> Iterator[dict[str, str]]:
    yield from redis_queue()


def _video(url: str, headers: dict[str, str], video_id: int) -> dict:
    return httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json()


def _upload(url: str, headers: dict[str, str], path: Path) -> int:
    with path.open("rb") as handle:
        response = httpx.post(
            f"{url}/api/projects/1/videos",
            headers=headers,
            files={"file": (path.name, handle)},
            timeout=60,
        )
    assert response.status_code == 202, response.text
    return response.json()["id"]


def _until(condition, what: str, timeout: float = 90):  # noqa: ANN001, ANN202
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)
    return value


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_the_api_and_workers_on_postgresql_and_redis(
    database_url: str, queue: dict[str, str], tmp_path: Path
) -> None:
    data_dir = tmp_path / "data"  # one media folder for all (media on S3 is yet to come)
    env = cli_env(database_url, TAPVID_JOB_LEASE_S="2", **queue_env(queue))
    add_lead_and_project(env, data_dir)
    port = free_port()
    serve = [*CLI, "serve", "--no-workers", "--data-dir", str(data_dir), "--port", str(port)]
    worker = [*CLI, "worker", "--data-dir", str(data_dir), "--concurrency", "1"]
    api = start_server(serve, env, port)
    url = f"http://127.0.0.1:{port}"
    workers: list[subprocess.Popen] = []
    db = Database(Settings.from_env(env={}, database_url=database_url).sqlalchemy_url)
    try:
        headers = lead_headers(url)
        small = _upload(url, headers, write_png_zip(make_frames(6, 32, 48), tmp_path / "s.zip"))
        client = redis.Redis.from_url(queue["queue_url"])
        ingest_queue = "huey.redis." + f"{queue['queue_name']}-ingest".replace("-", "")
        _until(lambda: client.llen(ingest_queue) == 1, "the API to send the ingest to Redis")
        client.close()
        assert _video(url, headers, small)["status"] == "queued"  # the API runs no job

        workers.append(subprocess.Popen(worker, env=env))
        video = _until(
            lambda: (v := _video(url, headers, small))["flow_status"] in ("ready", "failed") and v,
            "the small video's ingest and flow",
        )
        assert (video["status"], video["n_frames"], video["flow_status"]) == ("ready", 6, "ready")

        long = _upload(url, headers, write_long_video(tmp_path / "long.mp4"))
        _until(
            lambda: (
                (v := _video(url, headers, long))["status"] == "processing" and v["progress"] > 0
            ),
            "the long video's ingest to be under way",
        )
        os.kill(workers[0].pid, signal.SIGKILL)  # in the middle of the ingest
        workers[0].wait(10)
        workers.append(subprocess.Popen([*worker, "--queues", "ingest,flow"], env=env))
        video = _until(
            lambda: (v := _video(url, headers, long))["status"] in ("ready", "failed") and v,
            "the long video's ingest, on the second worker",
        )
        assert (video["status"], video["n_frames"]) == ("ready", 400)
        with db.read() as session:
            jobs = session.scalars(select(Job).order_by(Job.id)).all()
            ingests = [j for j in jobs if j.kind == "ingest" and j.payload["video_id"] == long]
            assert [(j.status, j.attempts, j.error) for j in ingests] == [("done", 2, None)]
            flows = [j.payload["video_id"] for j in jobs if j.kind == "flow"]
            assert flows == [small, long]  # one each: the killed run queued none
            assert session.scalar(select(func.count()).select_from(Video)) == 2
        frames = data_dir / "media" / "videos" / str(long) / "frames"
        assert len(list(frames.glob("*.jpg"))) == 400
    finally:
        for process in [api, *workers]:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in [api, *workers]:
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                process.kill()
        db.dispose()
