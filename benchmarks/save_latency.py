"""Save latency on a long real video: an open track (ENTER plus one MOVE 50 frames later)
saved again and again through the HTTP API, as an annotator nudging the MOVE does.

The video is ``vtest.avi`` from Debian's ``opencv-doc`` examples (795 frames of 768x576
pedestrians), fetched with ``apt-get download`` into ``build/opencv-doc/`` (not committed);
``--synthetic`` uses a generated video of the same size instead. The real server runs as a
subprocess on SQLite with the default flow engine. Once the video's flow is ready, a track is
made from an ENTER at frame 300 (on a walking pedestrian), and the MOVE goes at frame 350
where that track shows the point, as an annotator who corrects it by a pixel or two would
click; each save nudges the MOVE again (by up to 3 px, so every save has a new gap to solve
and a new propagation to the end of the video), and p50/p95 of the save latency are printed,
with the time of the track's creation (the same keyframes, the round's first save).
``--far`` puts the MOVE at a fixed spot 26 px from where the motion leads instead, where the
exact search runs into its time cut-off (``assist.track.MAX_SOLVE_SECONDS``) on every save.

Each round starts the server afresh (its caches empty): with the flow tile cache switched
off (``TAPVID_FLOW_TILE_CACHE_MB=0``: every save reads and decodes its flow again), then with
the default cache; a last round makes the same saves with ``interpolation: linear`` (no flow
read: what the API, the database and the JSON cost alone). ``--baseline REV`` runs the
flow rounds first on the server of git revision ``REV`` (exported with ``git archive``, on
its own data folder and flow store, so in the flow layout of that revision), for a
before/after in one run.

    .venv/bin/python benchmarks/save_latency.py [--saves 40] [--synthetic] [--far]
        [--baseline REV]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "build" / "opencv-doc"
CLI = [sys.executable, "-m", "server.cli"]
ENTER = {"t": 300, "x": 384.5, "y": 288.5, "kind": "ENTER"}
MOVE_T = 350
FAR_MOVE = (390.5, 290.5)
LOGIN = {"username": "lead", "password": "bench-password"}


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
    from scenes.gentle import make_video
    from scenes.render import write_video

    path = folder / "synthetic-795.mp4"
    write_video(make_video(seed=5, n_frames=795, height=576, width=768), path)
    return path


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Server:
    """The server of the source tree ``root`` on the data folder ``data``, while in a
    ``with`` block; ``url`` and ``headers`` (the lead's token) for requests."""

    def __init__(self, root: Path, data: Path, env: dict[str, str]) -> None:
        self.root, self.data, self.env = root, data, env

    def __enter__(self) -> Server:
        port = _port()
        command = [*CLI, "serve", "--port", str(port), "--data-dir", str(self.data)]
        self.process = subprocess.Popen(
            command, cwd=self.root, env=self.env, stdout=subprocess.DEVNULL
        )
        self.url = f"http://127.0.0.1:{port}"
        for _ in range(600):
            try:
                if httpx.get(f"{self.url}/api/health").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        else:
            self.process.kill()
            raise RuntimeError(f"the server of {self.root} did not start")
        token = httpx.post(f"{self.url}/api/auth/login", json=LOGIN).json()["token"]
        self.headers = {"Authorization": f"Bearer {token}"}
        return self

    def __exit__(self, *_: object) -> None:
        self.process.terminate()
        self.process.wait(30)


def setup(root: Path, data: Path, env: dict[str, str], source: Path) -> tuple[int, float]:
    """A lead, a project and ``source`` uploaded to the server of ``root``; returns the
    video's id once its flow is ready, and how long frames and flow took."""
    for command in (
        ["user", "add", "lead", "--role", "lead", "--password", LOGIN["password"]],
        ["project", "create", "Bench"],
    ):
        subprocess.run([*CLI, *command, "--data-dir", str(data)], cwd=root, env=env, check=True)
    with Server(root, data, env) as server:
        with source.open("rb") as handle:
            upload = httpx.post(
                f"{server.url}/api/projects/1/videos",
                headers=server.headers,
                files={"file": (source.name, handle, "video/x-msvideo")},
                timeout=300,
            )
        upload.raise_for_status()
        video_id = upload.json()["id"]
        start = time.perf_counter()
        while True:
            video = httpx.get(f"{server.url}/api/videos/{video_id}", headers=server.headers)
            video = video.json()
            if video["status"] == "failed" or video["flow_status"] in ("ready", "failed"):
                break
            time.sleep(1)
        if video["flow_status"] != "ready":
            raise RuntimeError(f"the flow of {source.name} failed: {video}")
    print(
        f"{source.name} on {root.name}: {video['n_frames']} frames of {video['width']}x"
        f"{video['height']}, frames and flow ready in {time.perf_counter() - start:.0f} s"
    )
    return video_id, time.perf_counter() - start


def carried(server: Server, video_id: int) -> tuple[float, float]:
    """Where the track of the ENTER alone has the point at frame ``MOVE_T``: what an
    annotator sees there before correcting it."""
    with httpx.Client(base_url=server.url, headers=server.headers, timeout=120) as client:
        track = client.post(f"/api/videos/{video_id}/tracks", json={"keyframes": [ENTER]})
        track.raise_for_status()
        x, y = track.json()["points"][MOVE_T]
    return float(x), float(y)


def saves(
    server: Server, video_id: int, move: tuple[float, float], n: int, interpolation: str
) -> tuple[float, list[float], str | None]:
    """Seconds to create one open track whose MOVE is at ``move`` (pixel centres; the
    server's first save, its caches empty) and per save of ``n`` edits nudging the MOVE
    around it; and the note of the last save."""
    x0, y0 = int(move[0]) + 0.5, int(move[1]) + 0.5
    keyframe = {"t": MOVE_T, "x": x0, "y": y0, "kind": "MOVE"}
    body = {"keyframes": [ENTER, keyframe], "interpolation": interpolation}
    with httpx.Client(base_url=server.url, headers=server.headers, timeout=120) as client:
        start = time.perf_counter()
        track = client.post(f"/api/videos/{video_id}/tracks", json=body)
        create = time.perf_counter() - start
        track.raise_for_status()
        revision, tid = track.json()["revision"], track.json()["id"]
        times = []
        for k in range(n):
            keyframe = {**keyframe, "x": x0 + (k % 7) - 3, "y": y0 + (k % 5) - 2}
            body = {"base_revision": revision, "keyframes": [ENTER, keyframe]}
            start = time.perf_counter()
            response = client.put(f"/api/tracks/{tid}", json=body)
            times.append(time.perf_counter() - start)
            response.raise_for_status()
            revision = response.json()["revision"]
    return create, times, response.json()["note"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--saves", type=int, default=40)
    parser.add_argument("--synthetic", action="store_true", help="a generated 795-frame video")
    parser.add_argument("--far", action="store_true", help="the MOVE far from the motion")
    parser.add_argument("--baseline", metavar="REV", help="also time the server of REV")
    args = parser.parse_args()
    env = {
        **os.environ,
        "TAPVID_DATABASE_URL": "",
        "TAPVID_ARGON2_TIME_COST": "1",
        "TAPVID_ARGON2_MEMORY_KIB": "8192",
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        source = synthetic(folder) if args.synthetic else vtest()
        trees = []
        if args.baseline:
            old = folder / f"baseline-{args.baseline}"
            old.mkdir()
            archive = subprocess.run(
                ["git", "archive", args.baseline], cwd=ROOT, check=True, capture_output=True
            )
            subprocess.run(["tar", "-x", "-C", str(old)], input=archive.stdout, check=True)
            trees.append((f"baseline {args.baseline}", old, folder / "data-baseline"))
        trees.append(("this tree", ROOT, folder / "data"))
        videos = {label: setup(root, data, env, source)[0] for label, root, data in trees}
        label, root, data = trees[-1]
        with Server(root, data, env) as server:
            move = FAR_MOVE if args.far else carried(server, videos[label])
        print(
            f"ENTER at ({ENTER['x']}, {ENTER['y']}) on frame {ENTER['t']}; MOVE on frame "
            f"{MOVE_T} nudged by up to 3 px around ({move[0]:.1f}, {move[1]:.1f}), "
            + ("a fixed spot far from the motion" if args.far else "where the track had it")
        )
        rounds = [
            (*tree, cache, "assist")
            for tree in trees
            for cache in ("tile cache off", "tile cache on")
        ]
        rounds.append((*trees[-1], "linear (no flow)", "linear"))  # the API, database, JSON alone
        results, notes = {}, set()
        for label, root, data, cache, interpolation in rounds:
            off = cache == "tile cache off"
            with Server(
                root, data, {**env, "TAPVID_FLOW_TILE_CACHE_MB": "0"} if off else env
            ) as server:
                create, times, note = saves(server, videos[label], move, args.saves, interpolation)
            notes.add(note)
            p50 = statistics.median(times) * 1e3
            p95 = statistics.quantiles(times, n=20)[18] * 1e3
            results[label, cache] = p50, p95
            print(f"  {label + ', ' + cache:32s} {len(times)} saves: p50 {p50:7.1f} ms"
                  f"  p95 {p95:7.1f} ms  max {max(times) * 1e3:7.1f} ms"
                  f"  (create {create * 1e3:6.1f} ms)")  # fmt: skip
        print(f"  notes of the last saves: {sorted(notes, key=str)}")
        p50, p95 = results["this tree", "tile cache on"]
        summary = f"  p95 with the cache {p95:.0f} ms (target <= 250 ms)"
        if args.baseline:
            b50, b95 = results[f"baseline {args.baseline}", "tile cache on"]
            summary += f"; {b95 / p95:.1f}x faster than the baseline's (p50 {b50 / p50:.1f}x)"
        print(summary)


if __name__ == "__main__":
    main()
