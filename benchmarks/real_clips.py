"""Tracking on real footage: the assist, the paper's objective, linear interpolation and the
model's pre-labels against hand labels of Debian's opencv-doc example clips.

The clips (``vtest.avi``: 795 frames of 768x576 pedestrians, static camera) are fetched by
``benchmarks/opencv_doc.py`` into ``build/opencv-doc/`` and uploaded to a real server
(``tapvid-annotator serve`` as a subprocess, SQLite, default flow engine) through ``POST
/api/projects/{pid}/videos``, as a user would; the server decodes them and computes their
flow. The labels are ours, committed in ``benchmarks/data/real_labels.json``: points a user
would pick (pedestrians' heads, a hand, static corners, cones that pedestrians walk in front
of), labelled by eye every 5 frames over 55-100 frames, with the frames where the point is
hidden marked occluded.

For each track and each keyframe spacing ``K`` (``--spacings``, default 10, 20 and 30 frames)
the annotator clicks the labels every ``K`` frames of each visible run: ``ENTER`` on its first
label, a ``MOVE`` every ``K`` frames after it and ``EXIT`` on its last visible label (before an
occlusion, or where the labels end). ``POST /api/videos/{vid}/interpolate`` makes the dense
track with ``assist``, ``paper`` and ``linear``, and the error is measured at the visible
labels that are not keyframes: median px, and the share within 4 px and within 8 px, per
method and per kind of track. Where the service's first answer had a gap whose exact search
was cut off at ``assist.track.MAX_SOLVE_SECONDS`` (its note says so; how often depends on
the machine's load), the same keyframes are asked for again once its background search has
finished (what the annotator's next save gets): the tables show those settled answers, and a
row ``all, 1st`` the first answers where they differ.

Pre-labels: ``POST /api/videos/{vid}/prelabels`` with each track's first label as the query
(one job for all the tracks of a clip), and the suggestion against the labels after the
query frame: median px where the suggestion has the point visible, the share of the visible
labels within 8 px (a frame the suggestion calls occluded counts as a miss), and how many
labels it agrees with on visibility. Next to it, the same single click as an ``ENTER`` alone
through ``/interpolate`` (``assist``: the point propagated on the stored flow to the end of
the video, visible throughout).

``--chaining``: instead, no server; the flow stage of the two-stage tracker
(``opticalflow.chains.chain_flow``) from each track's first label, on DIS flow of the decoded
frames (the server's engine) over the labelled stretch, without and with skips (flow between
frames ``--skip-intervals`` apart, default 4 and 16, at the clip's own size), scored as the
pre-labels are (occluded where the chain leaves the image or fails the forward-backward check).

``--engine NAME``: the round between clicks without a server, on flow of ``NAME``
(``opticalflow.engines``) computed on each clip's decoded labelled stretch (from the first
label of any track to the last), ``assist.track.dense_track`` answering as the service
does: to compare flow engines, ``dis`` in the same run as the baseline, without ingesting
the whole clip (the labelled stretches are 131 of ``vtest.avi``'s 795 frames and 91 of
``Megamind.avi``'s 270, which matters for a slow engine such as ``deepflow``).

``--quick``: one spacing (20) and one track of each kind. ``--no-interpolation`` and
``--no-prelabels`` leave out a round. The server stores the flow's skips of
``TAPVID_FLOW_SKIPS`` (default 16): ``TAPVID_FLOW_SKIPS= ... --no-interpolation`` measures the
pre-labels and the one click without them.

    .venv/bin/python benchmarks/real_clips.py [--quick] [--spacings 10 20 30]
        [--no-prelabels] [--checkpoint PATH]
    .venv/bin/python benchmarks/real_clips.py --chaining [--skip-intervals 4 16]
    .venv/bin/python benchmarks/real_clips.py --engine dis --engine deepflow --no-prelabels
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from opencv_doc import decoded, examples
from save_latency import CUT
from simulated_annotator import METHODS, Service

from assist.keyframes import Keyframe
from assist.track import MAX_SOLVE_SECONDS, GapCache, Interpolation, dense_track
from opticalflow.chains import chain_flow
from opticalflow.engines import DEFAULT_ENGINE, flows_in_memory, get_engine
from opticalflow.fields import ArrayFlow
from server.config import Settings

ROOT = Path(__file__).resolve().parents[1]
LABELS = ROOT / "benchmarks" / "data" / "real_labels.json"
KINDS = ("head", "fast", "static", "occluded")
SPACINGS = (10, 20, 30)
WITHIN = (4, 8)
SETTLE_SECONDS = 180.0  # to wait, in all, for the background searches of cut-off gaps


@dataclass(frozen=True)
class Track:
    """One labelled point: ``frames`` ``[N]``, ``points`` ``[N, 2]`` (NaN where occluded)."""

    name: str
    clip: str
    kind: str
    frames: np.ndarray
    points: np.ndarray

    @property
    def visible(self) -> np.ndarray:
        return ~np.isnan(self.points[:, 0])


def load_tracks(path: Path = LABELS) -> tuple[dict[str, dict], list[Track]]:
    """The clips' sizes and the labelled tracks of ``real_labels.json``."""
    doc = json.loads(path.read_text())
    tracks = []
    for track in doc["tracks"]:
        labels = track["labels"]
        points = [(np.nan, np.nan) if d.get("occluded") else (d["x"], d["y"]) for d in labels]
        tracks.append(
            Track(
                track["name"],
                track["clip"],
                track["kind"],
                np.array([d["t"] for d in labels]),
                np.array(points, dtype=float),
            )
        )
    return doc["clips"], tracks


def runs(visible: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` label indices of each run of visible labels."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], visible.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def keyframes(track: Track, spacing: int) -> tuple[list[Keyframe], set[int]]:
    """The clicks at spacing ``spacing`` (see the module's docstring) and the label indices
    they are on."""
    keys, used = [], set()
    for first, last in runs(track.visible):
        start = int(track.frames[first])
        chosen = [i for i in range(first, last) if (track.frames[i] - start) % spacing == 0]
        for i in [*chosen, last]:
            x, y = track.points[i]
            t = int(track.frames[i])
            if i == first:
                keys.append(Keyframe(t, float(x), float(y), "ENTER"))
            if i == last:
                keys.append(Keyframe(t, float(x), float(y), "EXIT"))
            elif i != first:
                keys.append(Keyframe(t, float(x), float(y), "MOVE"))
            used.add(i)
    return keys, used


def errors(track: Track, points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Pixel distances of the dense ``points`` ``[T, 2]`` (NaN where occluded) from the
    labels selected by ``mask``; NaN where the dense track has the point occluded."""
    dense = points[track.frames[mask]]
    return np.hypot(*(dense - track.points[mask]).T)


def summary(values: list[float]) -> str:
    """``median <=4px <=8px`` of errors (NaN: not visible, counted as a miss)."""
    if not values:
        return f"{'-':>6} {'-':>5} {'-':>5}"
    array = np.array(values)
    seen = array[~np.isnan(array)]
    median = f"{np.median(seen):6.1f}" if len(seen) else f"{'-':>6}"
    shares = " ".join(f"{np.mean(np.nan_to_num(array, nan=np.inf) <= d):5.0%}" for d in WITHIN)
    return f"{median} {shares}"


Errors = dict[tuple[int, str, str], list[float]]  # (spacing, method, track name) -> px


def interpolation_round(
    service: Service, videos: dict[str, int], tracks: list[Track], spacings: list[int]
) -> tuple[Errors, Errors]:
    """Errors at the labels that are not keyframes: of the service's settled answers and of
    its first ones. A first answer whose exact search was cut off at ``MAX_SOLVE_SECONDS``
    (its note names the gap) is asked for again, after the other requests, until the
    background search has finished it (``assist.track.FINISH_SECONDS``) or
    ``SETTLE_SECONDS`` have passed; the settled answers are what the tables show."""
    settled: Errors = {}
    first: Errors = {}
    cut: dict[tuple[int, str], int] = {}
    again = []
    for spacing in spacings:
        for track in tracks:
            keys, used = keyframes(track, spacing)
            mask = track.visible.copy()
            mask[list(used)] = False
            for method in METHODS:
                points, _, note = service.interpolate(videos[track.clip], keys, method)
                key = (spacing, method, track.name)
                first[key] = settled[key] = list(errors(track, points, mask))
                gaps = CUT.findall(note or "")
                cut[spacing, method] = cut.get((spacing, method), 0) + len(gaps)
                if gaps:
                    again.append((key, track, keys, mask))
    deadline = time.monotonic() + SETTLE_SECONDS
    still = []
    for key, track, keys, mask in again:
        while True:
            points, _, note = service.interpolate(videos[track.clip], keys, key[1])
            if not CUT.search(note or "") or time.monotonic() > deadline:
                break
            time.sleep(1)
        settled[key] = list(errors(track, points, mask))
        still += [
            f"{track.name} K={key[0]} {key[1]} frames {a}-{b}" for a, b in CUT.findall(note or "")
        ]
    for spacing in spacings:
        counts = ", ".join(f"{m} {cut[spacing, m]}" for m in METHODS)
        print(
            f"  K={spacing}: first answers with a gap cut off at {MAX_SOLVE_SECONDS:g} s: {counts}"
        )
    print(f"  still cut off when asked again: {', '.join(still) or 'none'}")
    return settled, first


class Stretches:
    """The service's ``interpolate`` without a server (``--engine``): ``dense_track`` on
    ``engine``'s flow of each clip's decoded labelled stretch, with a ``GapCache`` as the
    service has (a gap cut short is searched again in the background). Videos are named by
    clip."""

    def __init__(self, engine: str, tracks: list[Track]) -> None:
        self.cache = GapCache()
        self.flows: dict[str, tuple[int, ArrayFlow]] = {}
        for clip in sorted({t.clip for t in tracks}):
            mine = [t for t in tracks if t.clip == clip]
            t0, t1 = min(int(t.frames[0]) for t in mine), max(int(t.frames[-1]) for t in mine)
            began = time.perf_counter()
            frames = decoded(examples() / clip, t0, t1)
            forward, backward = flows_in_memory(frames, get_engine(engine), [1])[1]
            self.flows[clip] = (t0, ArrayFlow(forward, backward))
            print(f"  {clip}: {engine} flow of frames {t0}-{t1} in "
                  f"{time.perf_counter() - began:.0f} s", flush=True)  # fmt: skip

    def interpolate(
        self, clip: str, keys: list[Keyframe], method: Interpolation
    ) -> tuple[np.ndarray, np.ndarray, str | None]:
        t0, flow = self.flows[clip]
        shifted = [Keyframe(k.t - t0, k.x, k.y, k.kind) for k in keys]
        n_frames = len(flow.forward) + 1
        dense = dense_track(shifted, n_frames, method, flow, cache=self.cache, flow_key=clip)
        points = np.full((t0 + len(dense.points), 2), np.nan)
        points[t0:] = np.where(dense.occluded[:, None], np.nan, dense.points)
        occluded = np.concatenate([np.ones(t0, bool), dense.occluded])
        return points, occluded, dense.note


def report_interpolation(
    found: Errors, first: Errors, tracks: list[Track], spacings: list[int]
) -> None:
    """The tables of the settled answers, and a row of the first ones where they differ."""
    head = "  ".join(f"{m + ': median <=4px <=8px':>25}" for m in METHODS)
    for spacing in spacings:
        print(f"\nK = {spacing} frames between clicks; error at the labels between them")
        print(f"{'kind':9} {'labels':>6}  {head}")
        for kind in [*KINDS, "all"]:
            names = [t.name for t in tracks if kind in ("all", t.kind)]
            if not names:
                continue
            pooled = {m: sum((found[spacing, m, n] for n in names), []) for m in METHODS}
            row = "  ".join(f"{summary(pooled[m]):>25}" for m in METHODS)
            print(f"{kind:9} {len(pooled[METHODS[0]]):6d}  {row}")
        names = [t.name for t in tracks]
        if any(first[spacing, m, n] != found[spacing, m, n] for m in METHODS for n in names):
            pooled = {m: sum((first[spacing, m, n] for n in names), []) for m in METHODS}
            row = "  ".join(f"{summary(pooled[m]):>25}" for m in METHODS)
            print(f"{'all, 1st':9} {len(pooled[METHODS[0]]):6d}  {row}  (first answers, cut off)")
    print("\nper track, median px (assist / paper / linear) at each K:")
    print(f"{'track':28} {'kind':8} " + " ".join(f"{'K=' + str(k):>20}" for k in spacings))
    for track in tracks:
        cells = []
        for spacing in spacings:
            medians = [np.median(found[spacing, m, track.name]) for m in METHODS]
            cells.append(f"{' / '.join(f'{v:.1f}' for v in medians):>20}")
        print(f"{track.name:28} {track.kind:8} " + " ".join(cells))


def prelabel_round(
    service: Service, videos: dict[str, int], tracks: list[Track]
) -> dict[tuple[str, str], tuple[list[float], int, int]]:
    """By ``(row, track name)``, ``row`` in ``suggestion``/``one click``: the errors at the
    visible labels after the query (NaN where the row has the point occluded), and how many
    of all the labels after the query agree with it on visibility, of how many."""
    found = {}
    for clip, video_id in videos.items():
        mine = [t for t in tracks if t.clip == clip]
        queries = []
        for track in mine:
            first = int(np.argmax(track.visible))
            queries.append((track.frames[first], *track.points[first]))
        began = time.perf_counter()
        suggestions = service.prelabels(video_id, np.array(queries))
        print(
            f"  pre-labels of {len(mine)} points on {clip} in {time.perf_counter() - began:.0f} s"
        )
        for track, suggestion, (t, x, y) in zip(mine, suggestions, queries, strict=True):
            after = track.frames > t
            suggested = np.array(
                [p if p is not None else (np.nan, np.nan) for p in suggestion["points"]]
            )
            click = Keyframe(int(t), float(x), float(y), "ENTER")
            propagated, _, _ = service.interpolate(video_id, [click], "assist")
            for row, points in (("suggestion", suggested), ("one click", propagated)):
                shown = ~np.isnan(points[track.frames[after], 0])
                agree = int(np.sum(shown == track.visible[after]))
                found[row, track.name] = (
                    list(errors(track, points, after & track.visible)),
                    agree,
                    int(after.sum()),
                )
    return found


def chaining_round(
    tracks: list[Track], intervals: list[int]
) -> dict[tuple[str, str], tuple[list[float], int, int]]:
    """As :func:`prelabel_round`, rows ``chain`` and ``chain+skips``: each track's first label
    chained along DIS flow of the decoded clip over the labelled stretch, without and with
    skips of ``intervals`` frames."""
    engine = get_engine(DEFAULT_ENGINE)
    found = {}
    for track in tracks:
        first = int(np.argmax(track.visible))
        t0, t1 = int(track.frames[first]), int(track.frames[-1])
        frames = decoded(examples() / track.clip, t0, t1)
        skips = flows_in_memory(frames, engine, [1, *intervals])
        forward, backward = skips.pop(1)
        query = np.array([[0, *track.points[first]]])
        after = track.frames > t0
        for row, chosen in (("chain", None), ("chain+skips", skips)):
            chained = chain_flow(forward, backward, query, skips=chosen)
            points = np.full((t1 + 1, 2), np.nan)
            points[t0:] = np.where(chained.occluded[0][:, None], np.nan, chained.points[0])
            shown = ~np.isnan(points[track.frames[after], 0])
            found[row, track.name] = (
                list(errors(track, points, after & track.visible)),
                int(np.sum(shown == track.visible[after])),
                int(after.sum()),
            )
        print(f"  {track.name}: frames {t0}-{t1} chained", flush=True)
    return found


def report_prelabels(
    found: dict[tuple[str, str], tuple[list[float], int, int]],
    tracks: list[Track],
    rows: tuple[str, str] = ("suggestion", "one click"),
) -> None:
    print(f"\n{' and '.join(rows)} from each track's first label, against the labels after it")
    head = "  ".join(f"{r + ': median <=8px vis':>28}" for r in rows)
    print(f"{'track / kind':28} {'labels':>6}  {head}")

    def line(name: str, names: list[str]) -> None:
        cells = []
        for row in rows:
            values = sum((found[row, n][0] for n in names), [])
            agree = sum(found[row, n][1] for n in names)
            total = sum(found[row, n][2] for n in names)
            array = np.array(values)
            seen = array[~np.isnan(array)]
            median = f"{np.median(seen):6.1f}" if len(seen) else f"{'-':>6}"
            within = np.mean(np.nan_to_num(array, nan=np.inf) <= 8)
            cells.append(f"{median} {within:5.0%} {agree:3d}/{total:<3d}")
        count = sum(found[rows[0], n][2] for n in names)
        print((f"{name:28} {count:6d}  " + "  ".join(f"{c:>28}" for c in cells)).rstrip())

    for track in tracks:
        line(track.name, [track.name])
    for kind in [*KINDS, "all"]:
        names = [t.name for t in tracks if kind in ("all", t.kind)]
        if names:
            line(f"all {kind}" if kind != "all" else "all tracks", names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="K=20 and one track per kind")
    parser.add_argument("--spacings", type=int, nargs="+", default=list(SPACINGS))
    parser.add_argument("--no-prelabels", action="store_true", help="skip the model's round")
    parser.add_argument(
        "--no-interpolation", action="store_true", help="skip the round between clicks"
    )
    parser.add_argument("--checkpoint", default=None, help="server's TAP-Net (default shipped)")
    parser.add_argument("--chaining", action="store_true", help="the flow stage, no server")
    parser.add_argument("--skip-intervals", type=int, nargs="+", default=[4, 16])
    parser.add_argument(
        "--engine", action="append", default=[], help="the round between clicks, no server"
    )
    args = parser.parse_args()
    clips, tracks = load_tracks()
    spacings = args.spacings
    if args.quick:
        spacings = [20]
        tracks = [next(t for t in tracks if t.kind == kind) for kind in KINDS]
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    print(
        f"$ {shlex.join(['.venv/bin/python', 'benchmarks/real_clips.py', *sys.argv[1:]])}\n"
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit {commit}, load average "
        f"{' '.join(f'{v:.1f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs; "
        f"{len(tracks)} tracks, {sum(len(t.frames) for t in tracks)} labels, K = {spacings}; "
        f"server's flow skips: {Settings.from_env().flow_skips or 'none'}"
    )
    if args.chaining:
        found = chaining_round(tracks, args.skip_intervals)
        report_prelabels(found, tracks, ("chain", "chain+skips"))
        return
    for engine in args.engine:
        print(f"\nflow engine {engine!r}, no server:")
        local = Stretches(engine, tracks)
        found, first = interpolation_round(local, {c: c for c in clips}, tracks, spacings)  # type: ignore[arg-type]
        report_interpolation(found, first, tracks, spacings)
    if args.engine:
        return
    with tempfile.TemporaryDirectory() as tmp:
        service = Service(Path(tmp) / "data", args.checkpoint)
        try:
            videos = {}
            for clip in sorted({t.clip for t in tracks}):
                began = time.perf_counter()
                video = service.upload(examples() / clip)
                expected = clips[clip]
                got = {k: video[k] for k in expected}
                if got != expected:
                    raise RuntimeError(f"{clip}: the server has {got}, the labels {expected}")
                videos[clip] = video["id"]
                print(
                    f"  {clip}: {video['n_frames']} frames of {video['width']}x"
                    f"{video['height']}, frames and flow ready in "
                    f"{time.perf_counter() - began:.0f} s",
                    flush=True,
                )
            if not args.no_interpolation:
                found, first = interpolation_round(service, videos, tracks, spacings)
                report_interpolation(found, first, tracks, spacings)
            if not args.no_prelabels:
                report_prelabels(prelabel_round(service, videos, tracks), tracks)
        finally:
            service.close()


if __name__ == "__main__":
    main()
