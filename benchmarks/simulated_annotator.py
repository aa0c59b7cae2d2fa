"""Simulated annotator: how many clicks each interpolation mode needs for an accurate track,
on videos uploaded through the service's real ingest path.

Synthetic videos with exact ground truth, ``--scenes gentle`` (``scenes.gentle``, camera
shake on; 4 videos x 120 frames at 256x256 by default) or ``--scenes hard``
(``scenes.hard``: fast pans, shake, occluding sprites, motion blur, lighting, noise; 3 x 100
frames at 640x360 by default, evaluation seeds), are encoded with ``--codec`` (``h264``,
``vp9`` or ``mpeg4``, ``scenes.codecs``) and uploaded to a real server (``tapvid-annotator
serve`` as a subprocess, SQLite, the flow engine of ``TAPVID_FLOW_ENGINE``) through ``POST
/api/projects/{pid}/videos``; the server decodes them into its frames and computes its
flow. For each ground-truth track and each of its visible segments, the annotator places
``ENTER`` and ``EXIT`` at the segment's true ends, then repeatedly clicks the true position
at the frame where the current dense track is worst, until every visible frame is within
``--tolerance`` px at 256x256 scale (x scaled by 256/width and y by 256/height, as TAP-Vid
does) or the segment's click budget is spent. Every dense track is the server's answer to
``POST /api/videos/{vid}/interpolate`` with the segment's keyframes, for ``assist``,
``paper`` and ``linear``; at the end each track's keyframes go once more through it, whole,
and that answer is scored. Prints per visible segment the clicks, of which ``ENTER``/``EXIT``
and corrections, visible frames per click, final accuracy (``<1px``, ``<2px`` and
``<delta^x_avg`` at 256 scale) and the ratios against issue 15's targets (>= 4x fewer clicks
than linear, >= 1.5x fewer than paper, >= 20 frames per click).

``--hints`` adds a row, ``hint``: the same annotator on ``assist`` tracks, but it clicks
where the tool points (``assist.hints``, issue 15 item 3: the frame the flow doubts most, which
the tool computes without the truth) whenever that frame is off by more than the tolerance,
and looks for the worst frame itself only when the hinted one is fine or there is none. Both
policies stop when every visible frame is within tolerance; the row says how many of its
corrections were at the hinted frame. A second row, ``hint-only``, follows the hint alone: it
corrects at the hinted frame while that frame is off and stops as soon as it is fine or
there is none, trusting the rest of the track, so its ``<2px`` says how good a track is when
an annotator takes the tool's word for where to look (the truth decides only whether the
pointed frame needs a click, as the annotator's eye does). ``--hints`` also scores the
proposed ``EXIT``: for each true visible segment, an ``ENTER`` alone at its start, and the
``EXIT`` the tool then proposes (``assist.hints``) against the segment's true end: within 2
frames, early, late or none, and proposed at all where the segment runs to the video's end.

``--open-ends``: a segment that runs to the video's last frame gets no ``EXIT`` (every row):
an annotator leaves such a track open, and after its last keyframe the track follows the
flow to the end (``assist.track.propagate``; linear holds the point), so the last frame needs
a click only where that drifts.

``--prelabels`` adds a row, ``prelabel``: the annotator starts from a pre-label instead of
from scratch (issue 13, item 5), all through the API as a user would. It clicks each true
track's first visible point (one click, counted) and asks the server for pre-labels there
(``POST /api/videos/{vid}/prelabels``: the service's two-stage tracker on its stored flow,
``--checkpoint`` for the server's TAP-Net), accepts each suggestion (``POST
/api/suggestions/{id}/accept``, the job that fits the track's keyframes) and reads the
track's keyframes. Then, per true visible segment, it deletes the track's keyframes on
frames that are truly occluded (a click each), clicks ``ENTER`` and ``EXIT`` at the
segment's true ends unless the track has them there within tolerance, and corrects at the
worst frame as before. Clicks count every click the annotator made, none of the fitted
keyframes. It also prints the TAP-Vid metrics (``first`` queries, at 256x256 scale) of the
suggestions as the API returned them, of the accepted tracks before any correction, and of
the one click itself propagated on the stored flow (an ``ENTER`` alone through
``/interpolate``), per video pooled over the tracks and averaged over videos.

    .venv/bin/python benchmarks/simulated_annotator.py                    # gentle, H.264
    .venv/bin/python benchmarks/simulated_annotator.py --scenes hard      # 3 x 100, 640x360
    .venv/bin/python benchmarks/simulated_annotator.py --scenes hard --codec vp9
    .venv/bin/python benchmarks/simulated_annotator.py --prelabels        # + pre-labels
    .venv/bin/python benchmarks/simulated_annotator.py --hints            # + where to click
    .venv/bin/python benchmarks/simulated_annotator.py --open-ends        # open last segments
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from assist.hints import click_hints
from assist.keyframes import Keyframe
from assist.track import MAX_SOLVE_SECONDS, Interpolation
from model.tapvid import compute_tapvid_metrics
from opticalflow.engines import DEFAULT_ENGINE
from opticalflow.fields import ArrayFlow, VideoFlow
from opticalflow.store import FlowStore
from scenes.codecs import CODECS, write_video
from scenes.gentle import make_video as make_gentle
from scenes.hard import EVAL_SEEDS
from scenes.hard import make_video as make_hard

METHODS: tuple[Interpolation, ...] = ("assist", "paper", "linear")
PRELABEL = "prelabel"  # assist, starting from an accepted suggestion
HINT = "hint"  # assist, correcting where the tool's hint points
HINT_ONLY = "hint-only"  # assist, correcting only where the hint points, trusting the rest
THRESHOLDS = (1, 2, 4, 8, 16)
CLI = [sys.executable, "-m", "server.cli"]
PASSWORD = "bench-password"
MEDIA_TYPES = {".mp4": "video/mp4", ".webm": "video/webm", ".avi": "video/x-msvideo"}
DEFAULTS = {  # scene set -> videos, frames, width, height
    "gentle": (4, 120, 256, 256),
    "hard": (3, 100, 640, 360),
}


@dataclass
class Tally:
    """Totals of one method over every simulated segment."""

    segments: int = 0
    clicks: int = 0
    entries: int = 0  # of the clicks, those placing ENTER/EXIT (or deleting a keyframe)
    hinted: int = 0  # of the corrections, those at the frame the hint pointed to
    visible: int = 0
    unfinished: int = 0
    cut: int = 0  # gaps of the final tracks whose exact search hit MAX_SOLVE_SECONDS
    seconds: float = 0.0
    within: dict[int, int] = field(default_factory=lambda: dict.fromkeys(THRESHOLDS, 0))


def visible_runs(occluded: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` frames of each run of visible frames."""
    visible = np.concatenate([[False], ~occluded, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(visible))
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2], strict=True)]


class Service:
    """The real server as a subprocess on a fresh data folder, and a logged-in client."""

    def __init__(self, data: Path, checkpoint: str | None = None) -> None:
        self.data = data
        self.env = {
            **os.environ,
            "TAPVID_DATABASE_URL": "",
            "TAPVID_ARGON2_TIME_COST": "1",
            "TAPVID_ARGON2_MEMORY_KIB": "8192",
            **({"TAPVID_MODEL_CHECKPOINT": checkpoint} if checkpoint else {}),
        }
        for command in (
            ["user", "add", "lead", "--role", "lead", "--password", PASSWORD],
            ["project", "create", "Bench"],
        ):
            subprocess.run([*CLI, *command, "--data-dir", str(data)], env=self.env, check=True)
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        command = [*CLI, "serve", "--port", str(port), "--data-dir", str(data)]
        self.process = subprocess.Popen(command, env=self.env, stdout=subprocess.DEVNULL)
        url = f"http://127.0.0.1:{port}"
        for _ in range(600):
            try:
                if httpx.get(f"{url}/api/health").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        else:
            self.close()
            raise RuntimeError("the server did not start")
        login = httpx.post(f"{url}/api/auth/login", json={"username": "lead", "password": PASSWORD})
        if login.status_code != 200:
            self.close()
            raise RuntimeError(f"login failed: {login.status_code} {login.text}")
        headers = {"Authorization": f"Bearer {login.json()['token']}"}
        self.client = httpx.Client(base_url=url, headers=headers, timeout=600)

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(30)

    def upload(self, path: Path) -> dict[str, Any]:
        """Upload a video file into project 1 and wait until its frames and flow are ready."""
        with path.open("rb") as handle:
            response = self.client.post(
                "/api/projects/1/videos",
                files={"file": (path.name, handle, MEDIA_TYPES[path.suffix])},
            )
        response.raise_for_status()
        video_id = response.json()["id"]
        while True:
            video = self.client.get(f"/api/videos/{video_id}").json()
            if video["status"] == "failed" or video["flow_status"] == "failed":
                raise RuntimeError(f"ingest of {path.name} failed: {video}")
            if video["flow_status"] == "ready":
                return video
            time.sleep(1)

    def interpolate(
        self, video_id: int, keys: list[Keyframe], method: str
    ) -> tuple[np.ndarray, np.ndarray, str | None]:
        """The server's dense track for ``keys``: points ``[T, 2]`` (NaN where occluded),
        occluded ``[T]`` and its note."""
        response = self.client.post(
            f"/api/videos/{video_id}/interpolate",
            json={"keyframes": [k.as_dict() for k in keys], "interpolation": method},
        )
        response.raise_for_status()
        body = response.json()
        points = np.array([p if p is not None else (np.nan, np.nan) for p in body["points"]])
        return points, np.array(body["occluded"]), body["note"]

    def job(self, job: dict[str, Any]) -> dict[str, Any]:
        """Poll a job until it is done; raise if it failed."""
        while job["status"] in ("queued", "running"):
            time.sleep(0.2)
            job = self.client.get(f"/api/jobs/{job['id']}").json()
        if job["status"] != "done":
            raise RuntimeError(f"job {job['id']} ({job['kind']}) failed: {job['error']}")
        return job

    def prelabels(self, video_id: int, queries: np.ndarray) -> list[dict[str, Any]]:
        """The server's suggestions for ``queries`` ``[N, 3]`` ``(t, x, y)``, in order."""
        points = [{"t": int(t), "x": float(x), "y": float(y)} for t, x, y in queries]
        response = self.client.post(f"/api/videos/{video_id}/prelabels", json={"points": points})
        response.raise_for_status()
        job = self.job(response.json()["job"])
        listed = self.client.get(f"/api/videos/{video_id}/suggestions").json()
        return [s for s in listed if s["job_id"] == job["id"]]

    def accept(self, suggestion_id: int) -> dict[str, Any]:
        """Accept a suggestion (the server's job fits its keyframes): the track it made."""
        response = self.client.post(f"/api/suggestions/{suggestion_id}/accept", json={})
        response.raise_for_status()
        self.job(response.json()["job"])
        accepted = self.client.get(f"/api/suggestions/{suggestion_id}").json()
        return self.client.get(f"/api/tracks/{accepted['track_id']}").json()

    def flow(self, video_id: int) -> VideoFlow:
        """The flow the server stored for the video."""
        store = FlowStore.open(self.data / "media" / "videos" / str(video_id) / "flow.zarr")
        return ArrayFlow(store.forward[:], store.backward[:])


def annotate_segment(
    service: Service,
    video_id: int,
    truth: np.ndarray,
    start: int,
    end: int,
    method: Interpolation,
    scale: np.ndarray,
    tolerance: float,
    budget: int,
    given: dict[int, Keyframe] | None = None,
    hint_flow: VideoFlow | None = None,
    hints_only: bool = False,
    open_end: bool = False,
) -> tuple[list[Keyframe], int, int, int]:
    """The keyframes the annotator ends with on frames ``start..end`` (``truth`` ``[T, 2]``),
    the clicks it took, how many of them placed ``ENTER``/``EXIT`` (or fixed a wrong
    occlusion) and how many were at a hinted frame, starting from the ``given`` keyframes of
    a suggestion (frames in ``start..end``) when there are any. With ``hint_flow`` (the
    video's stored flow) it corrects where :func:`assist.hints.click_hints` points when that
    frame is off; with ``hints_only`` too, it stops when the pointed frame is fine or there is
    none, instead of looking for the worst frame itself. With ``open_end`` (a segment that
    runs to the video's last frame) it places no ``EXIT``: the track then follows the flow
    after its last keyframe, as the desk's open track does. ``scale`` ``(sx, sy)`` takes
    pixels to 256x256."""

    def click(t: int, kind: str) -> Keyframe:
        return Keyframe(t, float(truth[t, 0]), float(truth[t, 1]), kind)  # type: ignore[arg-type]

    def off(kf: Keyframe) -> float:
        return float(np.hypot(*((np.array([kf.x, kf.y]) - truth[kf.t]) * scale)))

    def close(kf: Keyframe | None, kind: str) -> bool:
        return kf is not None and kf.kind == kind and off(kf) <= tolerance

    given = given or {}
    if start == end:
        clicks = 0 if close(given.get(start), "ENTER") else 1  # ENTER and EXIT: one click
        ends = [click(start, "ENTER")] + ([] if open_end else [click(end, "EXIT")])
        return ends, clicks, clicks, 0
    keys = {t: Keyframe(k.t, k.x, k.y, "MOVE") for t, k in given.items() if start < t < end}
    # A suggested ENTER or EXIT inside the true segment is a wrong occlusion: a click each.
    clicks = sum(k.kind != "MOVE" for t, k in given.items() if start < t < end)
    for t, kind in ((start, "ENTER"), *(() if open_end else ((end, "EXIT"),))):
        if close(given.get(t), kind):
            keys[t] = given[t]
        else:
            keys[t] = click(t, kind)
            clicks += 1
    entries, hinted = clicks, 0
    while True:
        frames = sorted(keys)
        points, occluded, _ = service.interpolate(video_id, [keys[t] for t in frames], method)
        error = np.hypot(*((points[start : end + 1] - truth[start : end + 1]) * scale).T)
        error = np.nan_to_num(error, nan=np.inf)  # marked occluded inside the segment
        worst = int(np.argmax(error))
        if error[worst] <= tolerance or clicks >= budget:
            return [keys[t] for t in frames], clicks, entries, hinted
        target = start + worst
        if hint_flow is not None:
            pointed = click_hints(hint_flow, points, occluded, [keys[t] for t in frames])
            at = pointed.next_click
            if at is not None and start <= at <= end and error[at - start] > tolerance:
                target, hinted = at, hinted + 1
            elif hints_only:
                return [keys[t] for t in frames], clicks, entries, hinted
        keys[target] = click(target, "MOVE")
        clicks += 1


def make_scene(scenes: str, seed: int, n_frames: int, width: int, height: int) -> Any:
    """A gentle (``scenes.gentle``) or hard (``scenes.hard``, raw frames: the codec is the
    upload's) scene."""
    if scenes == "gentle":
        return make_gentle(seed, n_frames, height, width)
    return make_hard(EVAL_SEEDS[seed], n_frames, height, width)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", choices=sorted(DEFAULTS), default="gentle")
    parser.add_argument("--codec", choices=sorted(CODECS), default="h264")
    parser.add_argument("--quality", type=float, default=None, help="codec quality (CRF)")
    parser.add_argument("--videos", type=int, default=None, help="default: 4 gentle, 3 hard")
    parser.add_argument("--tracks", type=int, default=12, help="ground-truth tracks per video")
    parser.add_argument("--frames", type=int, default=None, help="default: 120 gentle, 100 hard")
    parser.add_argument("--width", type=int, default=None, help="default: 256 gentle, 640 hard")
    parser.add_argument("--height", type=int, default=None, help="default: 256 gentle, 360 hard")
    parser.add_argument("--tolerance", type=float, default=2.0, help="px at 256x256 scale")
    parser.add_argument("--budget", type=int, default=60, help="clicks per segment at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--prelabels", action="store_true", help="add the server's pre-labels")
    parser.add_argument("--hints", action="store_true", help="add the where-to-click policy")
    parser.add_argument(
        "--open-ends", action="store_true", help="no EXIT on segments that run to the end"
    )
    parser.add_argument("--checkpoint", default=None, help="server's TAP-Net (default shipped)")
    args = parser.parse_args()
    n_videos, n_frames, width, height = (
        given if given is not None else default
        for given, default in zip(
            (args.videos, args.frames, args.width, args.height), DEFAULTS[args.scenes], strict=True
        )
    )
    methods: list[str] = [
        *METHODS,
        *([HINT, HINT_ONLY] if args.hints else []),
        *([PRELABEL] if args.prelabels else []),
    ]
    scale = np.array([256 / width, 256 / height])
    print(
        f"{args.scenes} scenes: {n_videos} videos x {args.tracks} tracks, {n_frames} frames of "
        f"{width}x{height}, uploaded as {args.codec} (quality "
        f"{args.quality or CODECS[args.codec].default_quality:g}), server flow engine "
        f"{os.environ.get('TAPVID_FLOW_ENGINE', DEFAULT_ENGINE)!r}, tolerance "
        f"{args.tolerance} px at 256 scale, budget {args.budget} clicks/segment"
        f"{'; segments to the end left open' * args.open_ends}"
    )
    tallies = {m: Tally() for m in methods}
    exits: Counter[str] = Counter()
    scores: dict[str, list[dict[str, float]]] = {name: [] for name in PRELABEL_ROWS}
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        service = Service(Path(tmp) / "data", args.checkpoint)
        try:
            for v in range(n_videos):
                video = make_scene(args.scenes, args.seed + v, n_frames, width, height)
                began = time.perf_counter()
                path = write_video(
                    video.iter_frames(), Path(tmp) / f"video{v}", args.codec, args.quality
                )
                stored = service.upload(path)
                ingest_s = time.perf_counter() - began
                truth = video.sample_tracks(args.tracks, rng)
                print(
                    f"video {v}: {path.stat().st_size / 1e6:.2f} MB {path.suffix}, encoded, "
                    f"uploaded, frames and flow ready in {ingest_s:.0f} s; tracks "
                    f"{truth.occluded.mean():.1%} occluded",
                    flush=True,
                )
                suggested = None
                flow = service.flow(stored["id"]) if args.hints else None
                if args.prelabels:
                    began = time.perf_counter()
                    suggested, metrics = prelabel_tracks(service, stored["id"], truth, scale)
                    for name, values in metrics.items():
                        scores[name].append(values)
                    tallies[PRELABEL].seconds += time.perf_counter() - began
                    aj = ", ".join(f"{k} {v['AJ']:.1f}" for k, v in metrics.items())
                    print(
                        f"  pre-labels and accepted tracks in {time.perf_counter() - began:.0f}"
                        f" s; AJ {aj}",
                        flush=True,
                    )
                for n in range(args.tracks):
                    if flow is not None:
                        score_exits(
                            service, stored["id"], truth.points[n], truth.occluded[n], flow, exits
                        )
                    simulate_track(
                        service, stored["id"], truth.points[n], truth.occluded[n],
                        suggested[n] if suggested is not None else None, methods, tallies,
                        scale, args, flow,
                    )  # fmt: skip
        finally:
            service.close()
    report(tallies, args.tolerance)
    if args.hints:
        report_exits(exits)
    if args.prelabels:
        report_prelabels(scores)


EXIT_SLACK = 2  # frames: a proposed EXIT this close to the true end is a hit


def score_exits(
    service: Service,
    video_id: int,
    points: np.ndarray,
    occluded: np.ndarray,
    flow: VideoFlow,
    exits: Counter[str],
) -> None:
    """Per true visible segment of one track, what the tool proposes as its ``EXIT`` after an
    ``ENTER`` alone at the segment's first frame (counted into ``exits``)."""
    last = len(occluded) - 1
    for start, end in visible_runs(occluded):
        enter = [Keyframe(start, float(points[start, 0]), float(points[start, 1]), "ENTER")]
        dense, hidden, _ = service.interpolate(video_id, enter, "assist")
        proposed = [t for t in click_hints(flow, dense, hidden, enter).exits if t >= start]
        if end == last:
            exits["to the end: proposed" if proposed else "to the end: none"] += 1
        elif not proposed:
            exits["none"] += 1
        elif abs(proposed[0] - end) <= EXIT_SLACK:
            exits["hit"] += 1
        else:
            exits["early" if proposed[0] < end else "late"] += 1


def report_exits(exits: Counter[str]) -> None:
    ending = sum(exits[k] for k in ("hit", "early", "late", "none"))
    to_end = exits["to the end: proposed"] + exits["to the end: none"]
    print(
        f"\nproposed EXIT after a lone ENTER: of {ending} segments that end before the video "
        f"does, {exits['hit']} within {EXIT_SLACK} frames of the true end, {exits['early']} "
        f"early, {exits['late']} late, {exits['none']} with none; of {to_end} that run to the "
        f"end, {exits['to the end: proposed']} with one (wrongly)"
    )


def simulate_track(
    service: Service,
    video_id: int,
    points: np.ndarray,
    occluded: np.ndarray,
    suggestion: dict[int, Keyframe] | None,
    methods: list[str],
    tallies: dict[str, Tally],
    scale: np.ndarray,
    args: argparse.Namespace,
    flow: VideoFlow | None = None,
) -> None:
    """Annotate one ground-truth track with every method and add it to the tallies."""
    runs = visible_runs(occluded)
    for method in methods:
        tally = tallies[method]
        interpolation: Interpolation = (
            "assist" if method in (PRELABEL, HINT, HINT_ONLY) else method  # type: ignore[assignment]
        )
        began = time.perf_counter()
        keyframes: list[Keyframe] = []
        given: dict[int, Keyframe] = {}
        if method == PRELABEL:
            assert suggestion is not None
            given = suggestion
            deleted = sum(bool(occluded[t]) for t in given)  # keyframes on hidden frames
            tally.clicks += 1 + deleted  # the query click that asked for the pre-label, too
            tally.entries += 1 + deleted
        for start, end in runs:
            keys, clicks, entries, hinted = annotate_segment(
                service,
                video_id,
                points,
                start,
                end,
                interpolation,
                scale,
                args.tolerance,
                args.budget,
                {t: k for t, k in given.items() if start <= t <= end},
                flow if method in (HINT, HINT_ONLY) else None,
                method == HINT_ONLY,
                args.open_ends and end == len(occluded) - 1,
            )
            keyframes += keys
            tally.clicks += clicks
            tally.entries += entries
            tally.hinted += hinted
        dense, dense_occluded, note = service.interpolate(video_id, keyframes, interpolation)
        tally.seconds += time.perf_counter() - began
        tally.cut += (note or "").count("cut off")
        visible = ~occluded
        assert np.array_equal(dense_occluded, occluded)
        error = np.hypot(*((dense - points) * scale).T)[visible]
        tally.segments += len(runs)
        tally.visible += int(visible.sum())
        tally.unfinished += int(error.max(initial=0) > args.tolerance)
        for d in THRESHOLDS:
            tally.within[d] += int(np.count_nonzero(error < d))


PRELABEL_ROWS = ("suggestion", "accepted", "one click")


def prelabel_tracks(
    service: Service, video_id: int, truth: Any, scale: np.ndarray
) -> tuple[list[dict[int, Keyframe]], dict[str, dict[str, float]]]:
    """Per track, the keyframes of the track its accepted suggestion became (queried at its
    first visible point), and the TAP-Vid ``first`` metrics (256x256 scale) of the
    suggestions, of those tracks and of the query click alone propagated on the flow."""
    first = truth.occluded.argmin(axis=1)  # each track's first visible frame
    rows = np.arange(len(first))
    queries = np.column_stack([first, truth.points[rows, first]])
    suggestions = service.prelabels(video_id, queries)
    predicted: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {n: [] for n in PRELABEL_ROWS}
    out = []
    for suggestion, (t, x, y) in zip(suggestions, queries, strict=True):
        occluded = np.array(suggestion["occluded"])
        points = np.array([p if p is not None else (0.0, 0.0) for p in suggestion["points"]])
        predicted["suggestion"].append((points, occluded))
        click = Keyframe(int(t), float(x), float(y), "ENTER")
        dense, dense_occluded, _ = service.interpolate(video_id, [click], "assist")
        predicted["one click"].append((np.nan_to_num(dense), dense_occluded))
        if occluded.all():
            predicted["accepted"].append((points, occluded))
            out.append({})
            continue
        track = service.accept(suggestion["id"])
        dense = np.array([p if p is not None else (0.0, 0.0) for p in track["points"]])
        predicted["accepted"].append((dense, np.array(track["occluded"])))
        keys = [Keyframe(k["t"], k["x"], k["y"], k["kind"]) for k in track["keyframes"]]
        enters = {k.t for k in keys if k.kind == "ENTER"}
        out.append({k.t: k for k in keys if k.kind != "EXIT" or k.t not in enters})
    query_points = np.column_stack([first, np.zeros((len(first), 2))])[None]
    metrics = {}
    for name, pairs in predicted.items():
        values = compute_tapvid_metrics(
            query_points,
            truth.occluded[None],
            (truth.points * scale)[None],
            np.stack([o for _, o in pairs])[None],
            (np.stack([p for p, _ in pairs]) * scale)[None],
            "first",
        )
        metrics[name] = {
            "AJ": 100 * float(values["average_jaccard"][0]),
            "<d_avg": 100 * float(values["average_pts_within_thresh"][0]),
            "OA": 100 * float(values["occlusion_accuracy"][0]),
        }
    return out, metrics


def report_prelabels(scores: dict[str, list[dict[str, float]]]) -> None:
    """The TAP-Vid metrics of the pre-labels, averaged over videos."""
    print(f"\n{'first queries':14} {'AJ':>6} {'<d_avg':>7} {'OA':>6}   (averaged over videos)")
    for name, per_video in scores.items():
        mean = {k: np.mean([v[k] for v in per_video]) for k in ("AJ", "<d_avg", "OA")}
        print(f"{name:14} {mean['AJ']:6.1f} {mean['<d_avg']:7.1f} {mean['OA']:6.1f}")
    gain = np.mean([v["AJ"] for v in scores["suggestion"]]) - np.mean(
        [v["AJ"] for v in scores["one click"]]
    )
    print(f"pre-label AJ minus one click propagated on the flow: {gain:+.1f} (target >= +5)")


def report(tallies: dict[str, Tally], tolerance: float) -> None:
    print(
        f"\n{'method':8} {'segments':>8} {'clicks':>7} {'clicks/seg':>10} {'enter+exit':>10} "
        f"{'fixes/seg':>9} {'frames/click':>12} {'<1px':>7} {'<2px':>7} {'<d_avg':>7} "
        f"{'over tol':>8} {'cut':>4} {'time s':>7}"
    )
    for method, t in tallies.items():
        avg = np.mean([t.within[d] / t.visible for d in THRESHOLDS])
        print(
            f"{method:8} {t.segments:8d} {t.clicks:7d} {t.clicks / t.segments:10.2f} "
            f"{t.entries / t.segments:10.2f} {(t.clicks - t.entries) / t.segments:9.2f} "
            f"{t.visible / t.clicks:12.1f} {t.within[1] / t.visible:7.4f} "
            f"{t.within[2] / t.visible:7.4f} {avg:7.4f} {t.unfinished:8d} {t.cut:4d} "
            f"{t.seconds:7.1f}"
        )
    assist, paper, linear = (tallies[m].clicks for m in METHODS)
    if HINT in tallies:
        hint = tallies[HINT]
        print(
            f"\nclicking where the tool points: {hint.clicks / assist:.2f}x the clicks of "
            f"clicking the worst frame (target <= 1.25); {hint.hinted} of its "
            f"{hint.clicks - hint.entries} corrections at the hinted frame"
        )
        only = tallies[HINT_ONLY]
        print(
            f"clicking only where the tool points, trusting the rest: {only.clicks / assist:.2f}x "
            f"the clicks; {only.within[2] / only.visible:.1%} of visible frames within 2 px "
            f"(worst frame: {tallies['assist'].within[2] / tallies['assist'].visible:.1%}), "
            f"{only.unfinished} of the tracks over the tolerance somewhere"
        )
    if PRELABEL in tallies:
        print(
            f"\nclicks from accepted pre-labels / from scratch (assist): "
            f"{tallies[PRELABEL].clicks / assist:.2f}x ({tallies[PRELABEL].clicks} vs {assist}; "
            f"target <= 0.8)"
        )
    print(
        f"\nclicks linear/assist {linear / assist:.2f}x (target >= 4), "
        f"paper/assist {paper / assist:.2f}x (target >= 1.5), "
        f"assist frames/click {tallies['assist'].visible / assist:.1f} (target >= 20); "
        f"per visible segment: 'enter+exit' clicks placing ENTER/EXIT (pre-labels: also "
        f"deleting or fixing wrong occlusions), 'fixes/seg' the corrections; '<1px' share of "
        f"visible frames within 1 px after the corrections; 'over tol': tracks over "
        f"{tolerance} px anywhere; 'cut': gaps of the final tracks whose exact search was cut "
        f"off at {MAX_SOLVE_SECONDS:g} s"
    )


if __name__ == "__main__":
    main()
