"""Which dense flow follows tracked points best on the hard scenes: OpenCV's engines, side by
side, on the frames the service would store.

Issue #15 asks whether a flow engine better than DIS would make the track assist need fewer
corrections on compressed, shaking footage. This prints, per engine, the error of one
frame pair's flow at ground-truth points (``scenes.hard`` at 640x360, H.264 CRF 23 round
trip, ``--tracks`` sampled tracks per video): ``|p_t + F(p_t) - p_{t+1}|`` in pixels of the
video, with ``F`` read bilinearly as the assist reads it, over the points visible in both
frames, split into those within ``NEAR`` frames of the point's going behind something or
coming out (where the corrections go, ``docs/benchmarks.md``) and the rest; and seconds per
field. Engines: the service's (``opticalflow.engines``: DIS presets, Farneback, DeepFlow)
and the other dense flows of OpenCV's contrib modules (``cv2.optflow``), Dual TV-L1,
PCAFlow and dense RLOF, with OpenCV's defaults.

    .venv/bin/python benchmarks/flow_engines.py       # about 3 minutes on two cores
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from opticalflow.engines import DIS_PRESETS, get_engine
from opticalflow.fields import sample_flow
from scenes.codecs import round_trip
from scenes.hard import EVAL_SEEDS, make_video

NEAR = 3  # frames from an occlusion boundary that count as "near"
Flow = Callable[[np.ndarray, np.ndarray], np.ndarray]  # RGB frames -> [H, W, 2]


def _grey(make: Callable[[], Any]) -> Flow:
    """A contrib engine of OpenCV's defaults on grey frames (a fresh object per pair)."""

    def compute(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ga, gb = (cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in (a, b))
        return make().calc(ga, gb, None)

    return compute


def _rlof(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    bgr = (cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in (a, b))
    return cv2.optflow.calcOpticalFlowDenseRLOF(*bgr, None)


def engines() -> dict[str, Flow]:
    """The service's engines and OpenCV's other dense flows, by name."""
    names = [*(f"dis-{p}" for p in DIS_PRESETS), "farneback", "deepflow"]
    return {
        **{name: get_engine(name).compute for name in names},
        "tvl1": _grey(cv2.optflow.DualTVL1OpticalFlow_create),
        "pcaflow": _grey(cv2.optflow.createOptFlow_PCAFlow),
        "rlof": _rlof,
    }


def near_boundary(occluded: np.ndarray) -> np.ndarray:
    """``[N, T]``: frames within :data:`NEAR` of a change of the track's visibility."""
    change = np.zeros_like(occluded)
    change[:, 1:] |= occluded[:, 1:] != occluded[:, :-1]
    change[:, :-1] |= occluded[:, 1:] != occluded[:, :-1]
    near = change.copy()
    for k in range(1, NEAR):
        near[:, k:] |= change[:, :-k]
        near[:, :-k] |= change[:, k:]
    return near


def point_errors(flow: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``|p + F(p) - q|`` for points ``p`` ``[N, 2]`` and where they truly went, ``q``, with
    ``F`` read as the assist reads it (``opticalflow.fields.sample_flow``)."""
    return np.hypot(*(p + sample_flow(flow[None], 0, p) - q).T)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--videos", type=int, default=2, help="hard evaluation seeds 0..")
    parser.add_argument("--pairs", type=int, default=12, help="frame pairs per video")
    parser.add_argument("--tracks", type=int, default=300, help="ground-truth tracks per video")
    parser.add_argument("--engines", default=None, help="comma-separated (default: all here)")
    args = parser.parse_args()
    available = engines()
    names = args.engines.split(",") if args.engines else list(available)
    scenes = []
    for v in range(args.videos):
        video = make_video(EVAL_SEEDS[v], 100, 360, 640)
        truth = video.sample_tracks(args.tracks, np.random.default_rng(v))
        frames = round_trip(video.iter_frames(), "h264")
        scenes.append((frames, truth.points, truth.occluded, near_boundary(truth.occluded)))
    print(
        f"hard scenes: {args.videos} videos, 640x360, H.264 CRF 23, {args.pairs} pairs each, "
        f"{args.tracks} tracks; error px at 640x360; near = within {NEAR} frames of an "
        f"occlusion boundary; OpenCV {cv2.__version__}"
    )
    print(
        f"{'engine':<14} {'points':>7} {'median':>7} {'mean':>6} {'>1px':>6} {'>3px':>6} "
        f"{'near: median':>12} {'>1px':>6} {'far: median':>11} {'>1px':>6} {'s/field':>8}"
    )
    for name in names:
        near_e, far_e, seconds = [], [], []
        for frames, points, occluded, near in scenes:
            for t in np.linspace(0, len(frames) - 2, args.pairs).astype(int):
                began = time.perf_counter()
                flow = available[name](frames[t], frames[t + 1])
                seconds.append(time.perf_counter() - began)
                both = ~occluded[:, t] & ~occluded[:, t + 1]
                e = point_errors(flow, points[both, t], points[both, t + 1])
                close = near[both, t] | near[both, t + 1]
                near_e.append(e[close])
                far_e.append(e[~close])
        en, ef = np.concatenate(near_e), np.concatenate(far_e)
        e = np.concatenate([en, ef])
        print(
            f"{name:<14} {len(e):>7} {np.median(e):>7.3f} {e.mean():>6.3f} {(e > 1).mean():>6.1%}"
            f" {(e > 3).mean():>6.1%} {np.median(en):>12.3f} {(en > 1).mean():>6.1%}"
            f" {np.median(ef):>11.3f} {(ef > 1).mean():>6.1%} {np.median(seconds):>8.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
