"""Hostile requests against the real server process, each bounded in memory (the server's
RSS is sampled while it answers: under 500 MB of growth) and in time (every request answers
within the client's timeout): the assist on a 10,000-frame video with gaps of any length, a
zip bomb, and a zip of a 20000x20000 image.

The 10,000-frame 320x240 video is made as its jobs would leave it: a ready row and a
complete flow store, in which every frame pair holds the same smooth field (pair 0 is
written through ``FlowStore`` and its chunk files are linked for the others, since writing
20,000 fields one by one takes minutes)."""

from __future__ import annotations

import os
import threading
import time
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import zarr

from opticalflow.store import FlowStore
from server.config import Settings
from server.db.engine import Database
from server.db.models import Video
from server.media import LocalMedia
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
    media = LocalMedia(Settings.from_env(env={}, data_dir=data_dir).media_root)
    path = media.flow_location(video_id)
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


@dataclass
class Server:
    url: str
    headers: dict[str, str]
    pid: int
    database_url: str
    data_dir: Path

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, headers=self.headers, timeout=120)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    """The real server (``serve``, a subprocess) on SQLite, with a lead and project 1."""
    data_dir = tmp_path / "data"
    database_url = f"sqlite:///{data_dir / 'tapvid.sqlite3'}"
    env = cli_env(database_url)
    add_lead_and_project(env, data_dir)
    port = free_port()
    command = [*CLI, "serve", "--port", str(port), "--data-dir", str(data_dir)]
    process = start_server(command, env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        yield Server(url, lead_headers(url), process.pid, database_url, data_dir)
    finally:
        process.terminate()
        process.wait(30)


def _stored_nothing(server: Server) -> None:
    media = Settings.from_env(env={}, data_dir=server.data_dir).media_root
    assert list((media / "uploads").iterdir()) == []
    assert not (media / "videos").exists() or list((media / "videos").iterdir()) == []
    with server.client() as client:
        assert client.get("/api/projects/1/videos").json() == []


def _zip_bomb(path: Path) -> Path:
    """A 9 MB zip whose one image entry unpacks to 2 GiB of zeros."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        with archive.open("frames/0001.png", "w", force_zip64=True) as entry:
            for _ in range(2048):
                entry.write(bytes(2**20))
    return path


def _huge_png(width: int = 20000, height: int = 20000) -> bytes:
    """A valid 1-bit PNG of ``width x height`` black pixels in some 50 KB (1.2 GB as RGB)."""

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data).to_bytes(4, "big")
        return len(data).to_bytes(4, "big") + tag + data + crc

    rows = (b"\x00" + bytes((width + 7) // 8)) * 1000
    packer = zlib.compressobj(9)
    data = b"".join(packer.compress(rows) for _ in range(height // 1000)) + packer.flush()
    header = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([1, 0, 0, 0, 0])
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")
    )


def _upload(client: httpx.Client, path: Path) -> httpx.Response:
    with path.open("rb") as handle:
        return client.post(
            "/api/projects/1/videos", files={"file": (path.name, handle, "application/zip")}
        )


def test_zip_bombs_are_refused_from_their_headers(server: Server, tmp_path: Path) -> None:
    bomb = _zip_bomb(tmp_path / "bomb.zip")
    huge = tmp_path / "huge.zip"
    with zipfile.ZipFile(huge, "w") as archive:
        archive.writestr("frames/0001.png", _huge_png())
        archive.writestr("frames/0002.png", _huge_png())
    with server.client() as client:
        for path, message in [
            (bomb, "unpacks to 2147483648 bytes"),
            (huge, "over the limit of 40 megapixels"),
        ]:
            response, growth = _measured(server.pid, lambda p=path: _upload(client, p))
            assert response.status_code == 413, response.text
            assert message in response.json()["detail"], response.text
            assert str(server.data_dir) not in response.json()["detail"]
            assert growth < RSS_GROWTH_LIMIT, (path.name, growth / 2**20)
    _stored_nothing(server)


def kf(t: int, x: float, y: float, kind: str = "MOVE") -> dict[str, Any]:
    return {"t": t, "x": x, "y": y, "kind": kind}


def test_long_gaps_and_long_videos_are_answered_within_bounds(server: Server) -> None:
    video_id, pid = _long_video(server.database_url, server.data_dir), server.pid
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
    with server.client() as client:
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
