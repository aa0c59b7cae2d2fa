"""TAP-Net against a flow-chaining baseline on a held-out synthetic set (TAP-Vid metrics).

The set: ``--n24`` videos of 24 frames and ``--n100`` of 100 frames at 256x256 from
``assist.synthetic.make_video`` with seeds ``EVAL_SEED_BASE + i`` (``model.training``; the
training seeds are all ``>= 10**9``, so no evaluation video was seen in training), each with
``--tracks`` ground-truth tracks (two thirds on objects). Queries follow TAP-Vid: ``first``
(each track's first visible frame) and ``strided`` (every 5th frame where visible); the
metrics are ``model.tapvid.compute_tapvid_metrics`` averaged over videos.

The baseline is the paper's RAFT baseline with DIS flow (``assist.flow`` default engine):
from the query point, step frame by frame along forward flow (and backward flow for frames
before the query), the flow sampled bilinearly at the current point (nearest pixel outside
the frame); a point is occluded exactly when it lies outside the frame.

    .venv/bin/python benchmarks/tapnet_eval.py                  # a few minutes on two cores
    .venv/bin/python benchmarks/tapnet_eval.py --n24 4 --n100 1 # smoke run
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from assist.flow import get_engine
from assist.synthetic import make_video
from model.checkpoint import DEFAULT_CHECKPOINT
from model.tapnet import TapNetPredictor
from model.tapvid import (
    THRESHOLDS,
    average_over_videos,
    compute_tapvid_metrics,
    sample_queries_first,
    sample_queries_strided,
)
from model.training import EVAL_SEED_BASE

SIZE = 256
MODES = {"first": sample_queries_first, "strided": sample_queries_strided}


def sample_flow(flow: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear ``flow`` ``[H, W, 2]`` at image points ``xy`` ``[N, 2]`` as ``(x, y)``
    (pixel centres at ``+0.5``), clamped to the nearest pixel outside the frame."""
    h, w = flow.shape[:2]
    u = np.clip(xy[:, 0] - 0.5, 0, w - 1)
    v = np.clip(xy[:, 1] - 0.5, 0, h - 1)
    c0 = np.minimum(np.floor(u).astype(int), w - 2)
    r0 = np.minimum(np.floor(v).astype(int), h - 2)
    fu, fv = (u - c0)[:, None], (v - r0)[:, None]
    return (
        flow[r0, c0] * (1 - fu) * (1 - fv)
        + flow[r0, c0 + 1] * fu * (1 - fv)
        + flow[r0 + 1, c0] * (1 - fu) * fv
        + flow[r0 + 1, c0 + 1] * fu * fv
    )


def chain_flow(
    forward: np.ndarray, backward: np.ndarray, queries: np.ndarray, size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Flow-chained tracks.

    Args:
        forward: ``[T-1, H, W, 2]`` flow from frame ``i`` to ``i + 1``.
        backward: ``[T-1, H, W, 2]``, ``backward[i]`` from frame ``i + 1`` to ``i``.
        queries: ``[N, 3]`` as ``(t, x, y)``.
        size: ``(H, W)``.

    Returns:
        points ``[N, T, 2]`` as ``(x, y)``, occluded ``[N, T]`` (outside the frame).
    """
    n_frames = len(forward) + 1
    t_query = np.round(queries[:, 0]).astype(int)
    points = np.zeros((len(queries), n_frames, 2))
    points[np.arange(len(queries)), t_query] = queries[:, 1:]
    for t in range(n_frames - 1):  # forward from each query frame
        go = t_query <= t
        points[go, t + 1] = points[go, t] + sample_flow(forward[t], points[go, t])
    for t in range(n_frames - 1, 0, -1):  # backward
        go = t_query >= t
        points[go, t - 1] = points[go, t] + sample_flow(backward[t - 1], points[go, t])
    height, width = size
    outside = (points[..., 0] < 0) | (points[..., 0] >= width)
    outside |= (points[..., 1] < 0) | (points[..., 1] >= height)
    return points, outside


def evaluate(args: argparse.Namespace) -> dict[str, dict[str, dict[str, list]]]:
    """Per method, subset and mode, the list of per-video metric dicts."""
    torch.set_num_threads(args.threads)
    predictor = TapNetPredictor(args.checkpoint, device=args.device)
    engine = get_engine("dis")
    results: dict[str, dict[str, dict[str, list]]] = {
        m: {s: {q: [] for q in MODES} for s in ("24", "100")} for m in ("tapnet", "dis-chain")
    }
    seconds = {"tapnet": 0.0, "dis-chain": 0.0}
    plan = [("24", 24)] * args.n24 + [("100", 100)] * args.n100
    for i, (subset, n_frames) in enumerate(plan):
        video = make_video(EVAL_SEED_BASE + i, n_frames, SIZE, SIZE)
        frames = video.frames
        truth = video.sample_tracks(args.tracks, np.random.default_rng(EVAL_SEED_BASE + i))
        start = time.perf_counter()
        forward = np.stack([engine.compute(frames[t], frames[t + 1]) for t in range(n_frames - 1)])
        backward = np.stack([engine.compute(frames[t + 1], frames[t]) for t in range(n_frames - 1)])
        seconds["dis-chain"] += time.perf_counter() - start
        for mode, sample in MODES.items():
            q = sample(truth.occluded, truth.points, frames)
            txy = q["query_points"][0][:, [0, 2, 1]]  # (t, y, x) -> (t, x, y)
            start = time.perf_counter()
            predicted = predictor.predict(frames, txy)[:2]
            seconds["tapnet"] += time.perf_counter() - start
            start = time.perf_counter()
            chained = chain_flow(forward, backward, txy, (SIZE, SIZE))
            seconds["dis-chain"] += time.perf_counter() - start
            for method, (points, occluded) in (("tapnet", predicted), ("dis-chain", chained)):
                results[method][subset][mode].append(
                    compute_tapvid_metrics(
                        q["query_points"],
                        q["occluded"],
                        q["target_points"],
                        occluded[None],
                        points[None],
                        mode,
                    )
                )
        print(f"video {i + 1}/{len(plan)} ({n_frames} frames) done", flush=True)
    print("seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in seconds.items()))
    return results


def main() -> None:
    """Run the evaluation and print AJ, <delta^x_avg and OA per method, subset and mode, and
    each <delta^d (d = 1, 2, 4, 8, 16 px), which says whether points are lost or imprecise."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    p.add_argument("--n24", type=int, default=44, help="24-frame videos")
    p.add_argument("--n100", type=int, default=6, help="100-frame videos")
    p.add_argument("--tracks", type=int, default=10, help="ground-truth tracks per video")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default=None)
    args = p.parse_args()
    results = evaluate(args)
    within = "".join(f"{'<' + str(d):>6}" for d in THRESHOLDS)
    print(
        f"{'method':10} {'frames':>6} {'mode':8} {'videos':>6} {'AJ':>7} {'<d_avg':>7} {'OA':>7}"
        f"{within}"
    )
    for method, subsets in results.items():
        for mode in MODES:
            rows = [(s, subsets[s][mode]) for s in subsets]
            rows.append(("all", subsets["24"][mode] + subsets["100"][mode]))
            for subset, per_video in rows:
                if not per_video:
                    continue
                m = average_over_videos(per_video)
                print(
                    f"{method:10} {subset:>6} {mode:8} {len(per_video):6d} "
                    f"{100 * m['average_jaccard']:7.1f} "
                    f"{100 * m['average_pts_within_thresh']:7.1f} "
                    f"{100 * m['occlusion_accuracy']:7.1f}"
                    + "".join(f"{100 * m[f'pts_within_{d}']:6.1f}" for d in THRESHOLDS)
                )


if __name__ == "__main__":
    main()
