"""Simulated annotator: how many clicks each interpolation mode needs for an accurate track.

On synthetic videos with exact ground truth (``assist.synthetic``, camera shake on), for each
ground-truth track and each of its visible segments, an annotator places ``ENTER`` and
``EXIT`` at the segment's true ends, then repeatedly clicks the true position at the frame
where the current dense track is worst, until every visible frame is within ``--tolerance``
px at 256x256 scale or the segment's click budget is spent. The same segments run with
``assist``, ``paper`` and ``linear`` (``assist.track.dense_track``, flow from the default
engine, stored in a ``FlowStore`` and read back whole: the values the server reads). Prints
clicks per segment, visible frames per click, final accuracy (``<delta^x`` at 256 scale) and
the ratios against the issue's targets (>= 4x fewer clicks than linear, >= 1.5x fewer than
paper, >= 20 frames per click).

    .venv/bin/python benchmarks/simulated_annotator.py [--videos 4] [--tracks 12]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from assist.flow import DEFAULT_ENGINE, compute_video_flow, get_engine
from assist.flow_store import FlowStore
from assist.keyframes import Keyframe, parse_keyframes
from assist.synthetic import make_video
from assist.track import (
    MAX_SOLVE_SECONDS,
    ArrayFlow,
    Interpolation,
    VideoFlow,
    dense_track,
    interpolate_gap,
)

METHODS: tuple[Interpolation, ...] = ("assist", "paper", "linear")
THRESHOLDS = (1, 2, 4, 8, 16)


@dataclass
class Tally:
    """Totals of one method over every simulated segment."""

    segments: int = 0
    clicks: int = 0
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


def annotate_segment(
    truth: np.ndarray,
    start: int,
    end: int,
    method: Interpolation,
    flow: VideoFlow,
    scale: float,
    tolerance: float,
    budget: int,
) -> list[Keyframe]:
    """The keyframes the annotator ends with on frames ``start..end`` (``truth`` ``[T, 2]``).

    Gaps between consecutive keyframes are independent, so each is interpolated once and
    reused until a click splits it (the same ``interpolate_gap`` that ``dense_track`` runs).
    """

    def click(t: int, kind: str) -> Keyframe:
        return Keyframe(t, float(truth[t, 0]), float(truth[t, 1]), kind)  # type: ignore[arg-type]

    if start == end:
        return [click(start, "ENTER"), click(end, "EXIT")]
    keys = {start: click(start, "ENTER"), end: click(end, "EXIT")}
    gaps: dict[tuple[int, int], np.ndarray] = {}
    while True:
        frames = sorted(keys)
        track = np.empty((end - start + 1, 2))
        for a, b in zip(frames[:-1], frames[1:], strict=True):
            if (a, b) not in gaps:
                gaps[a, b] = interpolate_gap(keys[a], keys[b], method, flow)[0]
            track[a - start : b - start + 1] = gaps[a, b]
        error = np.linalg.norm(track - truth[start : end + 1], axis=1) * scale
        worst = int(np.argmax(error))
        if error[worst] <= tolerance or len(keys) >= budget:
            return [keys[t] for t in frames]
        keys[start + worst] = click(start + worst, "MOVE")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--tracks", type=int, default=12, help="ground-truth tracks per video")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", type=int, default=256, help="frame height and width, px")
    parser.add_argument("--tolerance", type=float, default=2.0, help="px at 256x256 scale")
    parser.add_argument("--budget", type=int, default=60, help="clicks per segment at most")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scale = 256 / args.size
    print(
        f"{args.videos} videos x {args.tracks} tracks, {args.frames} frames of "
        f"{args.size}x{args.size} (camera shake on), flow engine {DEFAULT_ENGINE!r}, "
        f"tolerance {args.tolerance} px at 256 scale, budget {args.budget} clicks/segment"
    )
    tallies = {m: Tally() for m in METHODS}
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        for v in range(args.videos):
            video = make_video(args.seed + v, args.frames, args.size, args.size)
            store = FlowStore.create(Path(tmp) / f"{v}.zarr", args.frames - 1, args.size, args.size)
            began = time.perf_counter()
            compute_video_flow(video.iter_frames(), get_engine(), store)
            flow_s = time.perf_counter() - began
            stored = FlowStore.open(Path(tmp) / f"{v}.zarr")
            flow = ArrayFlow(stored.forward[:], stored.backward[:])  # the stored values
            truth = video.sample_tracks(args.tracks, rng)
            print(f"video {v}: flow {flow_s:.1f} s", flush=True)
            for n in range(args.tracks):
                points, occluded = truth.points[n], truth.occluded[n]
                runs = visible_runs(occluded)
                for method in METHODS:
                    tally = tallies[method]
                    began = time.perf_counter()
                    keyframes: list[Keyframe] = []
                    for start, end in runs:
                        keys = annotate_segment(
                            points, start, end, method, flow, scale, args.tolerance, args.budget
                        )
                        keyframes += keys
                        tally.clicks += len({k.t for k in keys})
                    checked = parse_keyframes(keyframes, args.frames, args.size, args.size)
                    dense = dense_track(checked, args.frames, method, flow)
                    tally.seconds += time.perf_counter() - began
                    tally.cut += (dense.note or "").count("cut off")
                    visible = ~occluded
                    assert np.array_equal(dense.occluded, occluded)
                    error = np.linalg.norm(dense.points - points, axis=1)[visible] * scale
                    tally.segments += len(runs)
                    tally.visible += int(visible.sum())
                    tally.unfinished += int(error.max(initial=0) > args.tolerance)
                    for d in THRESHOLDS:
                        tally.within[d] += int(np.count_nonzero(error < d))
    report(tallies, args.tolerance)


def report(tallies: dict[Interpolation, Tally], tolerance: float) -> None:
    print(
        f"\n{'method':8} {'segments':>8} {'clicks':>7} {'clicks/seg':>10} {'frames/click':>12} "
        f"{'<2px':>7} {'<d_avg':>7} {'over tol':>8} {'cut':>4} {'time s':>7}"
    )
    for method, t in tallies.items():
        avg = np.mean([t.within[d] / t.visible for d in THRESHOLDS])
        print(
            f"{method:8} {t.segments:8d} {t.clicks:7d} {t.clicks / t.segments:10.2f} "
            f"{t.visible / t.clicks:12.1f} {t.within[2] / t.visible:7.4f} {avg:7.4f} "
            f"{t.unfinished:8d} {t.cut:4d} {t.seconds:7.1f}"
        )
    assist, paper, linear = (tallies[m].clicks for m in METHODS)
    print(
        f"\nclicks linear/assist {linear / assist:.2f}x (target >= 4), "
        f"paper/assist {paper / assist:.2f}x (target >= 1.5), "
        f"assist frames/click {tallies['assist'].visible / assist:.1f} (target >= 20); "
        f"tracks over {tolerance} px anywhere: counted in 'over tol'; 'cut': gaps of the final "
        f"tracks whose exact search was cut off at {MAX_SOLVE_SECONDS:g} s"
    )


if __name__ == "__main__":
    main()
