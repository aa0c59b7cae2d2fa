"""Save latency on a long real video: an open track (ENTER plus one MOVE 50 frames later)
saved again and again through the HTTP API, as an annotator nudging the MOVE does.

The video is ``vtest.avi`` from Debian's ``opencv-doc`` examples (795 frames of 768x576
pedestrians), fetched with ``apt-get download`` into ``build/opencv-doc/`` (not committed);
``--synthetic`` uses a generated video of the same size instead. The real server runs as a
subprocess on SQLite with the default flow engine; once the video's flow is ready, each
round saves ``--saves`` edits of one track, each moving the MOVE keyframe by a pixel or two
(a new gap to solve and a new propagation every time), and prints p50/p95 of the save
latency. Two rounds in the same run: the server with its flow tile cache switched off
(``TAPVID_FLOW_TILE_CACHE_MB=0``: every save decodes its flow again, the baseline), then
with the default cache.

    .venv/bin/python benchmarks/save_latency.py [--saves 40] [--synthetic]
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

CLI = [sys.executable, "-m", "server.cli"]
ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "build" / "opencv-doc"


def vtest() -> Path:
    """``vtest.avi`` from Debian's opencv-doc package (downloaded once into build/)."""
    found = list(CACHE.glob("x/usr/share/doc/opencv-doc/examples/data/vtest.avi"))
    if found:
        return found[0]
    CACHE.mkdir(parents=True, exist_ok=True)
    subprocess.run(["apt-get", "download", "opencv-doc"], cwd=CACHE, check=True)
    deb = next(CACHE.glob("opencv-doc_*.deb"))
    subprocess.run(["dpkg", "-x", str(deb), str(CACHE / "x")], check=True)
    return next(CACHE.glob("x/usr/share/doc/opencv-doc/examples/data/vtest.avi"))


def synthetic(folder: Path) -> Path:
    from assist.synthetic import make_video, write_video

    path = folder / "synthetic-795.mp4"
    write_video(make_video(seed=5, n_frames=795, height=576, width=768), path)
    return path


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def serve(data: Path, env: dict[str, str]) -> tuple[subprocess.Popen, str]:
    port = _port()
    command = [*CLI, "serve", "--port", str(port), "--data-dir", str(data)]
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    for _ in range(600):
        try:
            if httpx.get(f"{url}/api/health").status_code == 200:
                return process, url
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    process.kill()
    raise RuntimeError("the server did not start")


def saves(url: str, headers: dict[str, str], video_id: int, n: int) -> list[float]:
    """Seconds per save of ``n`` edits of one open track."""
    enter = {"t": 300, "x": 384.5, "y": 288.5, "kind": "ENTER"}
    with httpx.Client(base_url=url, headers=headers, timeout=120) as client:
        move = {"t": 350, "x": 390.5, "y": 290.5, "kind": "MOVE"}
        track = client.post(f"/api/videos/{video_id}/tracks", json={"keyframes": [enter, move]})
        track.raise_for_status()
        revision, tid = track.json()["revision"], track.json()["id"]
        times = []
        for k in range(n):
            move = {**move, "x": 390.5 + (k % 7) - 3, "y": 290.5 + (k % 5) - 2}
            body = {"base_revision": revision, "keyframes": [enter, move]}
            start = time.perf_counter()
            response = client.put(f"/api/tracks/{tid}", json=body)
            times.append(time.perf_counter() - start)
            response.raise_for_status()
            revision = response.json()["revision"]
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--saves", type=int, default=40)
    parser.add_argument("--synthetic", action="store_true", help="a generated 795-frame video")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        source = synthetic(folder) if args.synthetic else vtest()
        data = folder / "data"
        env = {
            **os.environ,
            "TAPVID_DATABASE_URL": "",
            "TAPVID_ARGON2_TIME_COST": "1",
            "TAPVID_ARGON2_MEMORY_KIB": "8192",
        }
        for command in (
            ["user", "add", "lead", "--role", "lead", "--password", "bench-password"],
            ["project", "create", "Bench"],
        ):
            subprocess.run([*CLI, *command, "--data-dir", str(data)], env=env, check=True)
        process, url = serve(data, env)
        try:
            token = httpx.post(
                f"{url}/api/auth/login", json={"username": "lead", "password": "bench-password"}
            ).json()["token"]
            headers = {"Authorization": f"Bearer {token}"}
            with source.open("rb") as handle:
                upload = httpx.post(
                    f"{url}/api/projects/1/videos",
                    headers=headers,
                    files={"file": (source.name, handle, "video/x-msvideo")},
                    timeout=300,
                )
            upload.raise_for_status()
            video_id = upload.json()["id"]
            start = time.perf_counter()
            while True:
                video = httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json()
                if video["status"] == "failed" or video["flow_status"] in ("ready", "failed"):
                    break
                time.sleep(1)
            print(
                f"{source.name}: {video['n_frames']} frames of {video['width']}x"
                f"{video['height']}, frames and flow ready in {time.perf_counter() - start:.0f} s"
                f" (flow {video['flow_status']})"
            )
        finally:
            process.terminate()
            process.wait(30)
        results = {}
        for label, cache_mb in (("tile cache off (baseline)", "0"), ("tile cache on", None)):
            round_env = {**env, "TAPVID_FLOW_TILE_CACHE_MB": cache_mb} if cache_mb else env
            process, url = serve(data, round_env)
            try:
                token = httpx.post(
                    f"{url}/api/auth/login",
                    json={"username": "lead", "password": "bench-password"},
                ).json()["token"]
                times = saves(url, {"Authorization": f"Bearer {token}"}, video_id, args.saves)
            finally:
                process.terminate()
                process.wait(30)
            p50 = statistics.median(times) * 1e3
            p95 = statistics.quantiles(times, n=20)[18] * 1e3
            results[label] = (p50, p95)
            print(f"  {label:28s} {len(times)} saves: p50 {p50:7.1f} ms  p95 {p95:7.1f} ms"
                  f"  first {times[0] * 1e3:7.1f} ms")  # fmt: skip
        (b50, b95), (c50, c95) = results.values()
        print(
            f"  p95 with the cache {c95:.0f} ms (target <= 250 ms), "
            f"{b95 / c95:.1f}x faster than without; p50 {b50 / c50:.1f}x"
        )
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
