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

``--hd`` measures the save on a 250-frame 1920x1080 video instead (issue 15): the repository's
scene generator (``scenes.gentle.make_video``, seed ``HD_SEED``) renders it to H.264 once
(kept in ``build/save-latency/``), the real ingest makes its frames and flow, and tracks
are made from the scene's ground truth as an annotator clicks them: ``ENTER`` where a point's
longest visible run starts, a ``MOVE`` on the true position every ``HD_EVERY`` frames,
``EXIT`` where the run ends before the video does. Each save then moves one keyframe of one
track (picked at random) by up to 3 px from its true position and ``PUT``s the track: the
service re-solves only the gaps next to that keyframe (``server.services.tracks.GAPS``).
It prints p50/p95 of those saves, how many of the tracks' flow gaps are exact after each save
and which were cut off at ``assist.track.MAX_SOLVE_SECONDS`` (their track's ``note`` names
them), and, in the same run, the solver against the heapq Dijkstra
(``benchmarks/assist_speed.py``). ``--busy N`` keeps N processes spinning on the CPU during
the saves, the load of a shared machine under which exact searches run into their cut-off;
``--baseline REV`` makes the same saves on the server of ``REV`` too, interleaved with this
tree's so that both meet the same load.

Each round starts the server afresh (its caches empty): with the flow tile cache switched
off (``TAPVID_FLOW_TILE_CACHE_MB=0``: every save reads and decodes its flow again), then with
the default cache; a last round makes the same saves with ``interpolation: linear`` (no flow
read: what the API, the database and the JSON cost alone). ``--baseline REV`` runs the
flow rounds first on the server of git revision ``REV`` (exported with ``git archive``, on
its own data folder and flow store, so in the flow layout of that revision), for a
before/after in one run.

    .venv/bin/python benchmarks/save_latency.py [--saves 40] [--synthetic] [--far]
        [--baseline REV]
    .venv/bin/python benchmarks/save_latency.py --hd [--saves 200] [--tracks 8]
        [--baseline REV] [--busy N]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from opencv_doc import examples

from assist.track import MAX_SOLVE_SECONDS, MIN_FLOW_GAP

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "server.cli"]
ENTER = {"t": 300, "x": 384.5, "y": 288.5, "kind": "ENTER"}
MOVE_T = 350
FAR_MOVE = (390.5, 290.5)
LOGIN = {"username": "lead", "password": "bench-password"}
HD_SEED, HD_FRAMES, HD_SIZE = 7, 250, (1080, 1920)
HD_EVERY = 25  # frames between a track's clicks (issue 15 measured 19-29 frames a click)
CUT = re.compile(r"frames (\d+)-(\d+): the clicks are far from where the motion leads")


def vtest() -> Path:
    """``vtest.avi`` from Debian's opencv-doc package (downloaded once into build/)."""
    return examples() / "vtest.avi"


def synthetic(folder: Path) -> Path:
    from scenes.gentle import make_video
    from scenes.render import write_video

    path = folder / "synthetic-795.mp4"
    write_video(make_video(seed=5, n_frames=795, height=576, width=768), path)
    return path


def hd_video() -> tuple[Any, Path]:
    """The 250-frame 1080p scene and its H.264 file (rendered once into build/)."""
    from scenes.gentle import make_video
    from scenes.render import write_video

    video = make_video(seed=HD_SEED, n_frames=HD_FRAMES, height=HD_SIZE[0], width=HD_SIZE[1])
    path = ROOT / "build" / "save-latency" / f"scene-{HD_SEED}-{HD_FRAMES}x1080p.mp4"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        partial = path.with_suffix(".partial.mp4")
        write_video(video, partial, crf=20)
        partial.rename(path)
        print(f"rendered {path.name} in {time.perf_counter() - start:.0f} s")
    return video, path


def hd_tracks(video: Any, n: int, seed: int) -> list[list[dict]]:
    """Keyframes of ``n`` tracks of the scene's ground truth whose longest visible run is at
    least 4 ``HD_EVERY`` frames: clicks on the true positions every ``HD_EVERY`` frames."""
    truth = video.sample_tracks(20 * n, np.random.default_rng(seed))
    height, width = HD_SIZE
    tracks = []
    for points, occluded in zip(truth.points, truth.occluded, strict=True):
        edges = np.diff(np.concatenate([[0], (~occluded).astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        longest = int(np.argmax(ends - starts))
        first, last = int(starts[longest]), int(ends[longest]) - 1
        if last - first < 4 * HD_EVERY:
            continue
        keyframes = [
            {
                "t": t,
                "x": float(np.clip(points[t, 0], 0.0, width - 1e-3)),
                "y": float(np.clip(points[t, 1], 0.0, height - 1e-3)),
                "kind": "MOVE",
            }
            for t in [*range(first, last, HD_EVERY), last]
        ]
        keyframes[0]["kind"] = "ENTER"
        if last < HD_FRAMES - 1:
            keyframes[-1]["kind"] = "EXIT"
        tracks.append(keyframes)
        if len(tracks) == n:
            break
    return tracks


def flow_gaps(keyframes: list[dict]) -> int:
    """How many gaps of a track (one segment) the assist solves on the flow."""
    pairs = zip(keyframes[:-1], keyframes[1:], strict=False)
    return sum(b["t"] - a["t"] >= MIN_FLOW_GAP for a, b in pairs)


def nudged(keyframes: list[dict], j: int, rng: random.Random) -> list[dict]:
    """``keyframes`` with keyframe ``j`` moved by up to 3 px per axis (within the image)."""
    out = [dict(kf) for kf in keyframes]
    height, width = HD_SIZE
    out[j]["x"] = min(max(out[j]["x"] + rng.randint(-3, 3), 0.0), width - 1e-3)
    out[j]["y"] = min(max(out[j]["y"] + rng.randint(-3, 3), 0.0), height - 1e-3)
    return out


def hd_main(args: argparse.Namespace, env: dict[str, str], folder: Path) -> None:
    """The ``--hd`` run: saves of one changed keyframe on a 250-frame 1080p video, on this
    tree and (``--baseline``) on an earlier one, with ``--busy`` processes burning CPU."""
    from assist_speed import dijkstra_ratio

    video, source = hd_video()
    tracks = hd_tracks(video, args.tracks, seed=11)
    trees = [("this tree", ROOT, folder / "data")]
    if args.baseline:
        old = export_tree(args.baseline, folder)
        trees.insert(0, (f"baseline {args.baseline}", old, folder / "data-baseline"))
    videos = {label: setup(root, data, env, source)[0] for label, root, data in trees}
    print(
        f"{len(tracks)} tracks of {min(map(len, tracks))}-{max(map(len, tracks))} keyframes "
        f"every {HD_EVERY} frames, {sum(map(flow_gaps, tracks))} flow gaps in all"
        + (f"; {args.busy} processes burning CPU during the saves" if args.busy else "")
    )
    rng = random.Random(12)
    with contextlib.ExitStack() as stack:
        rounds = [
            stack.enter_context(HdRound(label, Server(root, data, env), videos[label]))
            for label, root, data in trees
        ]
        for one in rounds:
            one.create(tracks)
        with busy(args.busy):
            for k in range(args.saves):
                i = k % len(tracks)
                keyframes = nudged(tracks[i], rng.randrange(len(tracks[i])), rng)
                for one in rounds if k % 2 else rounds[::-1]:  # each tree first every other save
                    one.save(i, keyframes)
    for one in rounds:
        one.report()
    ratio = dijkstra_ratio(quick=False)
    print(f"  the solver against the heapq Dijkstra in the same run: {ratio:.0f}x (target >= 300x)")


class HdRound:
    """One tree's server in the ``--hd`` run, while in a ``with`` block: its tracks, the
    saves made to them (the same saves on every tree, interleaved, so that every tree meets
    the same load) and what they answered."""

    def __init__(self, label: str, server: Server, video_id: int) -> None:
        self.label, self.server, self.video_id = label, server, video_id
        self.times: list[float] = []
        self.creates: list[float] = []
        self.uncut: list[float] = []  # the times of the saves whose answer names no cut gap
        self.gaps_after = self.cut_after = 0
        self.cut: set[tuple[int, int, int]] = set()

    def __enter__(self) -> HdRound:
        self.server.__enter__()
        self.client = httpx.Client(
            base_url=self.server.url, headers=self.server.headers, timeout=300
        )
        return self

    def __exit__(self, *exc: object) -> None:
        self.client.close()
        self.server.__exit__(*exc)

    def create(self, tracks: list[list[dict]]) -> None:
        self.ids, self.revisions = [], []
        for keyframes in tracks:
            start = time.perf_counter()
            response = self.client.post(
                f"/api/videos/{self.video_id}/tracks", json={"keyframes": keyframes}
            )
            self.creates.append(time.perf_counter() - start)
            response.raise_for_status()
            self.ids.append(response.json()["id"])
            self.revisions.append(response.json()["revision"])

    def save(self, i: int, keyframes: list[dict]) -> None:
        body = {"base_revision": self.revisions[i], "keyframes": keyframes}
        start = time.perf_counter()
        response = self.client.put(f"/api/tracks/{self.ids[i]}", json=body)
        self.times.append(time.perf_counter() - start)
        response.raise_for_status()
        self.revisions[i] = response.json()["revision"]
        found = CUT.findall(response.json()["note"] or "")
        self.gaps_after += flow_gaps(keyframes)
        self.cut_after += len(found)
        self.cut |= {(self.ids[i], int(a), int(b)) for a, b in found}
        if not found:
            self.uncut.append(self.times[-1])

    def report(self) -> None:
        label, times, uncut = self.label, self.times, self.uncut
        p50 = statistics.median(times) * 1e3
        p95 = statistics.quantiles(times, n=20)[18] * 1e3
        print(
            f"  {label}: creating the {len(self.creates)} tracks (every gap solved): p50 "
            f"{statistics.median(self.creates) * 1e3:.0f} ms, max {max(self.creates) * 1e3:.0f} ms"
        )
        print(
            f"  {label}: {len(times)} saves of one changed keyframe: p50 {p50:.1f} ms  p95 "
            f"{p95:.1f} ms  max {max(times) * 1e3:.1f} ms (target p95 <= 150 ms); the "
            f"{len(uncut)} naming no cut gap: p50 {statistics.median(uncut) * 1e3:.1f} ms  p95 "
            f"{statistics.quantiles(uncut, n=20)[18] * 1e3:.1f} ms"
        )
        print(
            f"  {label}: exact gaps after each save: {1 - self.cut_after / self.gaps_after:.1%} "
            f"of {self.gaps_after} (target >= 95 %); cut off at {MAX_SOLVE_SECONDS:g} s: "
            + (", ".join(f"track {t} frames {a}-{b}" for t, a, b in sorted(self.cut)) or "none")
        )


@contextlib.contextmanager
def busy(n: int) -> Iterator[None]:
    """``n`` processes spinning on the CPU while in the block: the load of a shared machine,
    under which exact searches run into their cut-off, made on purpose."""
    spin = "import itertools\nfor _ in itertools.count(): pass"
    spinners = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(n)]
    try:
        yield
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


def export_tree(rev: str, folder: Path) -> Path:
    """The source tree of git revision ``rev`` (``git archive``) in a folder of ``folder``."""
    old = folder / f"baseline-{rev}"
    old.mkdir()
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(old)], input=archive.stdout, check=True)
    return old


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
    parser.add_argument("--hd", action="store_true", help="250 frames of 1080p (see above)")
    parser.add_argument("--tracks", type=int, default=8, help="tracks saved in turn (--hd)")
    parser.add_argument("--busy", type=int, default=0, help="CPU-burning processes (--hd)")
    args = parser.parse_args()
    env = {
        **os.environ,
        "TAPVID_DATABASE_URL": "",
        "TAPVID_ARGON2_TIME_COST": "1",
        "TAPVID_ARGON2_MEMORY_KIB": "8192",
    }
    if args.hd:
        with tempfile.TemporaryDirectory() as tmp:
            hd_main(args, env, Path(tmp))
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        source = synthetic(folder) if args.synthetic else vtest()
        trees = []
        if args.baseline:
            old = export_tree(args.baseline, folder)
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
