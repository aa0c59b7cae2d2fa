"""Hostile requests against the real server process: the assist's work for one request is
bounded in memory (the server's RSS is sampled while it answers) and in time (every request
answers within the client's timeout), however long the video and the gaps.

The 10,000-frame 320x240 video is made as its jobs would leave it: a ready row and a
complete flow store, in which every frame pair holds the same smooth field (pair 0 is
written through ``FlowStore`` and its chunk files are linked for the others, since writing
20,000 fields one by one takes minutes)."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import zarr

from assist.flow_store import FlowStore
from server.config import Settings
from server.db.engine import Database
from server.db.models import Video
from server.media import MediaStore
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
)

N_FRAMES, WIDTH, HEIGHT = 10_000, 320, 240
RSS_GROWTH_LIMIT = 500 * 2**20


def _smooth_field() -> np.ndarray:
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    return np.stack([0.6 + np.sin(y / 23.0), 0.2 * np.cos(x / 31.0)], axis=-1).astype(np.float32)


def _long_video(database_url: str, data_dir: Path) -> int:
    """A ready 10,000-frame video of project 1 with complete flow; returns its id."""
    db = Database(database_url)
    with db.write() as session:
        video = Video(
            project_id=1, name="long.mp4", source_kind="video", status="ready", progress=1.0,
            n_frames=N_FRAMES, width=WIDTH, height=HEIGHT, fps=25.0, source_width=WIDTH,
            source_height=HEIGHT, flow_status="ready", flow_progress=1.0,
        )  # fmt: skip
        session.add(video)
        session.commit()
        video_id = video.id
    db.dispose()
    path = MediaStore(Settings.from_env(env={}, data_dir=data_dir).media_root).flow_path(video_id)
    store = FlowStore.create(path, N_FRAMES - 1, HEIGHT, WIDTH)
    field = _smooth_field()
    store.write("forward", 0, field)
    store.write("backward", 0, -field)
    for direction in ("forward", "backward"):
        first = sorted((path / direction / "c" / "0").rglob("*"))
        for pair in range(1, N_FRAMES - 1):
            for chunk in (f for f in first if f.is_file()):
                target = path / direction / "c" / str(pair) / chunk.relative_to(first[0].parent)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.link(chunk, target)
    zarr.open_group(str(path), mode="r+").attrs["complete"] = True
    return video_id


def _rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def _measured(pid: int, request: Any) -> tuple[httpx.Response, int]:
    """``request()``'s response and the server's RSS growth while it ran (sampled)."""
    baseline, peak, done = _rss(pid), [0], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], _rss(pid))
            time.sleep(0.01)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        response = request()
    finally:
        done.set()
        sampler.join()
    return response, max(peak[0] - baseline, 0)


@pytest.fixture
def long_server(tmp_path: Path) -> Iterator[tuple[str, dict[str, str], int, int]]:
    """The real server on SQLite with the long video: ``(url, headers, video id, pid)``."""
    data_dir = tmp_path / "data"
    database_url = f"sqlite:///{tmp_path / 'data' / 'tapvid.sqlite3'}"
    env = cli_env(database_url)
    add_lead_and_project(env, data_dir)
    video_id = _long_video(database_url, data_dir)
    port = free_port()
    command = [*CLI, "serve", "--port", str(port), "--data-dir", str(data_dir)]
    process = start_server(command, env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        yield url, lead_headers(url), video_id, process.pid
    finally:
        process.terminate()
        process.wait(30)


def kf(t: int, x: float, y: float, kind: str = "MOVE") -> dict[str, Any]:
    return {"t": t, "x": x, "y": y, "kind": kind}


def test_long_gaps_and_long_videos_are_answered_within_bounds(long_server: Any) -> None:
    url, headers, video_id, pid = long_server
    many = [kf(0, 10, 10, "ENTER")]
    many += [kf(t, 10 + (t % 40) * 7, 200 - (t % 60) * 3) for t in range(20, N_FRAMES, 20)]
    cases = {
        "the whole video as one gap": ([kf(0, 10, 10, "ENTER"), kf(9999, 300, 5)], "apart"),
        "a 2,000-frame gap": ([kf(0, 10, 10, "ENTER"), kf(2000, 300, 200)], "apart"),
        "a 20-frame gap, open to the end": (
            [kf(100, 40, 40, "ENTER"), kf(120, 52, 41)],
            "after frame 720 the point stays",
        ),
        "500 gaps with clicks off the flow": (many, None),
    }
    with httpx.Client(base_url=url, headers=headers, timeout=120) as client:
        for name, (keyframes, note) in cases.items():
            response, growth = _measured(
                pid,
                lambda k=keyframes: client.post(
                    f"/api/videos/{video_id}/interpolate", json={"keyframes": k}
                ),
            )
            assert response.status_code == 200, (name, response.text)
            body = response.json()
            assert len(body["points"]) == N_FRAMES, name
            assert note is None or note in (body["note"] or ""), (name, body["note"])
            print(f"{name}: {growth / 2**20:.0f} MB, {response.elapsed.total_seconds():.2f} s")
            assert growth < RSS_GROWTH_LIMIT, (name, growth / 2**20)
        # A save shares the code: the whole video as one gap, stored.
        response, growth = _measured(
            pid,
            lambda: client.post(
                f"/api/videos/{video_id}/tracks",
                json={"keyframes": cases["the whole video as one gap"][0]},
            ),
        )
        assert response.status_code == 201, response.text
        assert growth < RSS_GROWTH_LIMIT, growth / 2**20
