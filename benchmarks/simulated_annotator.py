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

``--prelabels`` adds a row, ``prelabel``: the annotator starts from a TAP-Net pre-label
instead of from scratch (issue 7, item 5). The model (``--checkpoint``, default the shipped
one) predicts each track from its first visible point; the suggestion is accepted as the
service does (``server.services.prelabels.keyframes_for``: sparse keyframes reproducing it
within 1 px through the ``assist`` interpolation). Then, per true visible segment, the
annotator deletes the suggestion's keyframes on frames that are truly occluded (a click
each), clicks ``ENTER`` and ``EXIT`` at the segment's true ends unless the suggestion has
them there within tolerance, and corrects at the worst frame as before. Clicks count every
click the annotator made, none of the suggestion's own keyframes.

    .venv/bin/python benchmarks/simulated_annotator.py [--videos 4] [--tracks 12]
    .venv/bin/python benchmarks/simulated_annotator.py --prelabels   # + TAP-Net pre-labels
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
PRELABEL = "prelabel"  # assist, starting from an accepted TAP-Net suggestion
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
    given: dict[int, Keyframe] | None = None,
) -> tuple[list[Keyframe], int]:
    """The keyframes the annotator ends with on frames ``start..end`` (``truth`` ``[T, 2]``)
    and the clicks it took, starting from the ``given`` keyframes of a suggestion (frames in
    ``start..end``) when there are any.

    Gaps between consecutive keyframes are independent, so each is interpolated once and
    reused until a click splits it (the same ``interpolate_gap`` that ``dense_track`` runs).
    """

    def click(t: int, kind: str) -> Keyframe:
        return Keyframe(t, float(truth[t, 0]), float(truth[t, 1]), kind)  # type: ignore[arg-type]

    def close(kf: Keyframe | None, kind: str) -> bool:
        off = np.hypot(kf.x - truth[kf.t, 0], kf.y - truth[kf.t, 1]) * scale if kf else np.inf
        return kf is not None and kf.kind == kind and off <= tolerance

    given = given or {}
    if start == end:
        clicks = 0 if close(given.get(start), "ENTER") else 1  # ENTER and EXIT: one click
        return [click(start, "ENTER"), click(end, "EXIT")], clicks
    keys = {t: Keyframe(k.t, k.x, k.y, "MOVE") for t, k in given.items() if start < t < end}
    # A suggested ENTER or EXIT inside the true segment is a wrong occlusion: a click each.
    clicks = sum(k.kind != "MOVE" for t, k in given.items() if start < t < end)
    for t, kind in ((start, "ENTER"), (end, "EXIT")):
        if close(given.get(t), kind):
            keys[t] = given[t]
        else:
            keys[t] = click(t, kind)
            clicks += 1
    gaps: dict[tuple[Keyframe, Keyframe], np.ndarray] = {}  # a click may replace a keyframe
    while True:
        frames = sorted(keys)
        track = np.empty((end - start + 1, 2))
        for a, b in zip(frames[:-1], frames[1:], strict=True):
            gap = (keys[a], keys[b])
            if gap not in gaps:
                gaps[gap] = interpolate_gap(keys[a], keys[b], method, flow)[0]
            track[a - start : b - start + 1] = gaps[gap]
        error = np.linalg.norm(track - truth[start : end + 1], axis=1) * scale
        worst = int(np.argmax(error))
        if error[worst] <= tolerance or clicks >= budget:
            return [keys[t] for t in frames], clicks
        keys[start + worst] = click(start + worst, "MOVE")
        clicks += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--tracks", type=int, default=12, help="ground-truth tracks per video")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", type=int, default=256, help="frame height and width, px")
    parser.add_argument("--tolerance", type=float, default=2.0, help="px at 256x256 scale")
    parser.add_argument("--budget", type=int, default=60, help="clicks per segment at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--prelabels", action="store_true", help="add TAP-Net pre-labels")
    parser.add_argument("--checkpoint", default=None, help="TAP-Net weights (default shipped)")
    args = parser.parse_args()
    methods: list[str] = [*METHODS, PRELABEL] if args.prelabels else list(METHODS)
    predictor = None
    if args.prelabels:
        from model.tapnet import TapNetPredictor

        predictor = TapNetPredictor(args.checkpoint, device="cpu")
        print(f"pre-labels: {predictor.name} ({predictor.checkpoint_sha256})")
    scale = 256 / args.size
    print(
        f"{args.videos} videos x {args.tracks} tracks, {args.frames} frames of "
        f"{args.size}x{args.size} (camera shake on), flow engine {DEFAULT_ENGINE!r}, "
        f"tolerance {args.tolerance} px at 256 scale, budget {args.budget} clicks/segment"
    )
    tallies = {m: Tally() for m in methods}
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
            suggested = prelabel_keyframes(predictor, video, truth, flow) if predictor else None
            for n in range(args.tracks):
                points, occluded = truth.points[n], truth.occluded[n]
                runs = visible_runs(occluded)
                for method in methods:
                    tally = tallies[method]
                    began = time.perf_counter()
                    keyframes: list[Keyframe] = []
                    given = {}
                    if method == PRELABEL:
                        assert suggested is not None
                        given = suggested[n]
                        tally.clicks += sum(occluded[t] for t in given)  # deleted keyframes
                    for start, end in runs:
                        keys, clicks = annotate_segment(
                            points,
                            start,
                            end,
                            "assist" if method == PRELABEL else method,  # type: ignore[arg-type]
                            flow,
                            scale,
                            args.tolerance,
                            args.budget,
                            {t: k for t, k in given.items() if start <= t <= end},
                        )
                        keyframes += keys
                        tally.clicks += clicks
                    checked = parse_keyframes(keyframes, args.frames, args.size, args.size)
                    dense = dense_track(
                        checked,
                        args.frames,
                        "assist" if method == PRELABEL else method,  # type: ignore[arg-type]
                        flow,
                    )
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


def prelabel_keyframes(
    predictor: Any, video: Any, truth: Any, flow: VideoFlow
) -> list[dict[int, Keyframe]]:
    """Per track, the keyframes of its TAP-Net suggestion accepted as the service does."""
    from server.services.prelabels import EDGE, keyframes_for

    first = truth.occluded.argmin(axis=1)  # each track's first visible frame
    rows = np.arange(len(first))
    queries = np.column_stack([first, truth.points[rows, first]])
    points, occluded, _ = predictor.predict(video.frames, queries)
    size = video.frames.shape[1]
    out = []
    for p, o in zip(points.astype(np.float64).clip(0, size - EDGE), occluded, strict=True):
        if o.all():
            out.append({})
            continue
        keys = keyframes_for(p, o, "assist", flow)
        out.append(
            {
                k.t: k
                for k in keys
                if k.kind != "EXIT" or k.t not in {j.t for j in keys if j.kind == "ENTER"}
            }
        )
    return out


def report(tallies: dict[str, Tally], tolerance: float) -> None:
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
    if PRELABEL in tallies:
        print(
            f"\nclicks from TAP-Net pre-labels / from scratch (assist): "
            f"{tallies[PRELABEL].clicks / assist:.2f}x ({tallies[PRELABEL].clicks} vs {assist})"
        )
    print(
        f"\nclicks linear/assist {linear / assist:.2f}x (target >= 4), "
        f"paper/assist {paper / assist:.2f}x (target >= 1.5), "
        f"assist frames/click {tallies['assist'].visible / assist:.1f} (target >= 20); "
        f"tracks over {tolerance} px anywhere: counted in 'over tol'; 'cut': gaps of the final "
        f"tracks whose exact search was cut off at {MAX_SOLVE_SECONDS:g} s"
    )


if __name__ == "__main__":
    main()
