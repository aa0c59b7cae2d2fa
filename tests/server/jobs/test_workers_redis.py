"""The contract of issue 17 with real processes: ``serve --no-workers`` (the API only) and
``tapvid-annotator worker`` processes on PostgreSQL and Redis, with one media folder, and
then with the media on S3 (SeaweedFS, ``tests/s3.py``) and each process on a data folder of
its own. A video uploaded over HTTP is ingested and gets its flow on a worker; a worker
SIGKILLed in the middle of an ingest does not stop the video from finishing on another, and
nothing is stored twice."""

from __future__ import annotations

import os
import signal
import subprocess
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
from tests.s3 import S3Server
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
    stop_processes,
    until,
    upload_video,
    video_state,
)
from tests.server.queues import queue_env, redis_queue


@pytest.fixture
def queue() -> Iterator[dict[str, str]]:
    yield from redis_queue()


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
        small = upload_video(
            url, headers, write_png_zip(make_frames(6, 32, 48), tmp_path / "s.zip")
        )
        client = redis.Redis.from_url(queue["queue_url"])
        ingest_queue = "huey.redis." + f"{queue['queue_name']}-ingest".replace("-", "")
        until(lambda: client.llen(ingest_queue) == 1, "the API to send the ingest to Redis")
        client.close()
        assert video_state(url, headers, small)["status"] == "queued"  # the API runs no job

        workers.append(subprocess.Popen(worker, env=env))
        video = until(
            lambda: (
                (v := video_state(url, headers, small))["flow_status"] in ("ready", "failed") and v
            ),
            "the small video's ingest and flow",
        )
        assert (video["status"], video["n_frames"], video["flow_status"]) == ("ready", 6, "ready")

        long = upload_video(url, headers, write_long_video(tmp_path / "long.mp4"))
        until(
            lambda: (
                (v := video_state(url, headers, long))["status"] == "processing"
                and v["progress"] > 0
            ),
            "the long video's ingest to be under way",
        )
        os.kill(workers[0].pid, signal.SIGKILL)  # in the middle of the ingest
        workers[0].wait(10)
        workers.append(subprocess.Popen([*worker, "--queues", "ingest,flow"], env=env))
        video = until(
            lambda: (v := video_state(url, headers, long))["status"] in ("ready", "failed") and v,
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
        stop_processes([api, *workers])
        db.dispose()


def _busy(folders: list[Path], video_id: int) -> list[int]:
    """Which of the workers' data folders hold a working folder of the video's ingest (with
    media on S3 it downloads the source into its scratch and decodes there)."""
    return [
        i
        for i, folder in enumerate(folders)
        if any((folder / "scratch" / "work").glob(f"*-{video_id}-*"))
    ]


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_an_api_and_two_workers_share_only_postgresql_redis_and_s3(
    database_url: str, queue: dict[str, str], s3: S3Server, tmp_path: Path
) -> None:
    media_url = s3.media_url()
    env = cli_env(  # the quickest flow: 400 frames of 640x480 in seconds
        database_url,
        TAPVID_JOB_LEASE_S="2",
        TAPVID_FLOW_ENGINE="dis-ultrafast",
        **queue_env(queue),
        **s3.env(media_url),
    )
    api_dir, worker_dirs = tmp_path / "api", [tmp_path / "worker-0", tmp_path / "worker-1"]
    add_lead_and_project(env, api_dir)
    port = free_port()
    serve = [*CLI, "serve", "--no-workers", "--data-dir", str(api_dir), "--port", str(port)]
    api = start_server(serve, env, port)
    url = f"http://127.0.0.1:{port}"
    workers = [
        subprocess.Popen([*CLI, "worker", "--data-dir", str(d), "--concurrency", "1"], env=env)
        for d in worker_dirs
    ]
    db = Database(Settings.from_env(env={}, database_url=database_url).sqlalchemy_url)
    try:
        headers = lead_headers(url)
        small = upload_video(
            url, headers, write_png_zip(make_frames(8, 64, 96), tmp_path / "s.zip")
        )
        video = until(
            lambda: (
                (v := video_state(url, headers, small))["flow_status"] in ("ready", "failed") and v
            ),
            "the small video's ingest and flow on the workers",
        )
        assert (video["status"], video["n_frames"], video["flow_status"]) == ("ready", 8, "ready")
        frame = httpx.get(f"{url}/api/videos/{small}/frames/7", headers=headers)
        assert frame.content == s3.get(media_url, f"videos/{small}/frames/000007.jpg")
        keyframes = [{"t": 0, "x": 40.0, "y": 30.0, "kind": "ENTER"}]
        preview = httpx.post(
            f"{url}/api/videos/{small}/interpolate", headers=headers, json={"keyframes": keyframes}
        ).json()  # the API reads the flow that a worker wrote, from S3
        assert (preview["method"], preview["note"]) == ("assist", None)

        long = upload_video(url, headers, write_long_video(tmp_path / "long.mp4"))
        [busy] = until(lambda: _busy(worker_dirs, long), "the long video's ingest on a worker")
        until(
            lambda: (
                (v := video_state(url, headers, long))["status"] == "processing"
                and v["progress"] > 0
            ),
            "the long video's ingest to be under way",
        )
        os.kill(workers[busy].pid, signal.SIGKILL)  # in the middle of the ingest
        workers[busy].wait(10)
        video = until(  # on the other worker, once the lease of the killed run expired
            lambda: (
                (v := video_state(url, headers, long))["flow_status"] in ("ready", "failed") and v
            ),
            "the long video's ingest and flow on the other worker",
        )
        assert (video["status"], video["n_frames"], video["flow_status"]) == ("ready", 400, "ready")
        with db.read() as session:
            jobs = session.scalars(select(Job).order_by(Job.id)).all()
            ingests = [j for j in jobs if j.kind == "ingest" and j.payload["video_id"] == long]
            assert [(j.status, j.attempts, j.error) for j in ingests] == [("done", 2, None)]
            flows = [(j.payload["video_id"], j.status) for j in jobs if j.kind == "flow"]
            assert flows == [(small, "done"), (long, "done")]  # the killed run queued none
        frames = s3.keys(media_url, f"videos/{long}/frames")
        assert len(frames) == 400 and frames[-1].endswith("/000399.jpg")
        assert not (api_dir / "media").exists()  # the machines share nothing but the services
        survivor = worker_dirs[1 - busy]
        assert list((survivor / "scratch" / "work").iterdir()) == []
        assert not (survivor / "media").exists()
    finally:
        stop_processes([api, *workers])
        db.dispose()
