"""TAP-Net against flow chaining on a held-out synthetic set (TAP-Vid metrics), and the
headroom table: where flow chaining loses its AJ.

The set: ``--n24`` videos of 24 frames and ``--n100`` of 100 frames at 256x256, ``--scenes
gentle`` (``scenes.gentle.make_video`` with seeds ``EVAL_SEED_BASE + i`` of
``model.training``; the training seeds are all ``>= 10**9``) or ``--scenes hard``
(``scenes.hard.make_video`` with evaluation seeds ``scenes.hard.EVAL_SEEDS[i]``, through an
H.264 round trip as an uploaded video is; training seeds are ``>= TRAIN_SEED_BASE``), each
with ``--tracks`` ground-truth tracks (two thirds on objects). So no evaluation video was
seen in training. Queries follow TAP-Vid: ``first`` (each track's first visible frame) and
``strided`` (every 5th frame where visible); the metrics are
``model.tapvid.compute_tapvid_metrics`` averaged over videos.

The baseline is the paper's RAFT baseline with DIS flow (``opticalflow.engines`` default engine):
from the query point, step frame by frame along forward flow (and backward flow for frames
before the query), the flow sampled bilinearly at the current point (nearest pixel outside
the frame; ``opticalflow.chains.chain_flow``, the flow stage of the two-stage tracker); a point
is occluded exactly when it lies outside the frame (``dis-chain``). The headroom rows take
chaining apart: ``chain+fb`` also marks occluded every frame where the step into it fails
the forward-backward check (``|w + w'|^2 > 0.01 (|w|^2 + |w'|^2) + 0.5``, Sundaram et al.
2010, ``w'`` the reverse flow at the step's end); ``chain+true-vis``
chaining's positions with the true occlusion (what perfect visibility would give);
``true+chain-vis`` and ``true+fb-vis`` the true positions with chaining's visibility,
without and with the check (what perfect positions would give). ``skip-chain`` chains
with skips as well (``opticalflow.chains``: flow between frames 2-32 apart, ``--skips``, each
step from whichever frame behind gives the most consistent chain, after MFT), occluded
where it leaves the image or its chosen step fails the check. ``two-stage`` is
``model.two_stage.TwoStagePredictor`` on the same flow with the same TAP-Net and the refiner
of ``--refiner`` (default: an untrained one, as no refiner ships yet), its flow stage given
the same skips; ``two-stage-init`` is the tracker's initialisation, which is what an
untrained refiner returns: the chain (with skips) with the check, re-found at TAP-Net's
match where the flow lost the point. TAP-Net, the initialisation and the refined tracks
come from one pass of the tracker (``tapnet`` is the global stage's own match, as
``TapNetPredictor.predict`` gives it), its features computed
once per video for both query modes.

    .venv/bin/python benchmarks/tapnet_eval.py                  # a few minutes on two cores
    .venv/bin/python benchmarks/tapnet_eval.py --scenes hard
    .venv/bin/python benchmarks/tapnet_eval.py --n24 4 --n100 1 # smoke run
    .venv/bin/python benchmarks/tapnet_eval.py --refiner runs/refiner/best.pt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from model.checkpoint import DEFAULT_CHECKPOINT
from model.refiner import load_refiner
from model.tapnet import TapNetPredictor
from model.tapvid import (
    THRESHOLDS,
    average_over_videos,
    compute_tapvid_metrics,
    sample_queries_first,
    sample_queries_strided,
)
from model.training import EVAL_SEED_BASE
from model.two_stage import TwoStagePredictor
from opticalflow.chains import chain_flow
from opticalflow.engines import SKIP_INTERVALS, flows_in_memory, get_engine
from opticalflow.fields import ArrayFlow
from scenes.gentle import make_video
from scenes.hard import EVAL_SEEDS
from scenes.hard import make_video as make_hard

SIZE = 256
MODES = {"first": sample_queries_first, "strided": sample_queries_strided}
METHODS = (
    "tapnet",
    "two-stage",
    "two-stage-init",
    "dis-chain",
    "chain+fb",
    "skip-chain",
    "chain+true-vis",
    "true+chain-vis",
    "true+fb-vis",
)


def evaluate(args: argparse.Namespace) -> dict[str, dict[str, dict[str, list]]]:
    """Per method, subset and mode, the list of per-video metric dicts."""
    torch.set_num_threads(args.threads)
    torch.set_grad_enabled(False)
    predictor = TapNetPredictor(args.checkpoint, device=args.device)
    refiner = load_refiner(args.refiner)[0] if args.refiner else None
    two_stage = TwoStagePredictor(predictor, refiner)
    engine = get_engine("dis")
    results: dict[str, dict[str, dict[str, list]]] = {
        m: {s: {q: [] for q in MODES} for s in ("24", "100")} for m in METHODS
    }
    seconds = {"two-stage": 0.0, "dis-chain": 0.0, "skip flows": 0.0}
    plan = [("24", 24)] * args.n24 + [("100", 100)] * args.n100
    for i, (subset, n_frames) in enumerate(plan):
        if args.scenes == "hard":
            seed = EVAL_SEEDS[i]
            video = make_hard(seed, n_frames, SIZE, SIZE, codec="h264")
        else:
            seed = EVAL_SEED_BASE + i
            video = make_video(seed, n_frames, SIZE, SIZE)
        frames = video.frames
        truth = video.sample_tracks(args.tracks, np.random.default_rng(seed))
        start = time.perf_counter()
        forward, backward = flows_in_memory(frames, engine, (1,))[1]
        seconds["dis-chain"] += time.perf_counter() - start
        start = time.perf_counter()
        skips = flows_in_memory(frames, engine, args.skips)
        seconds["skip flows"] += time.perf_counter() - start
        start = time.perf_counter()
        features = two_stage.features(frames)
        seconds["two-stage"] += time.perf_counter() - start
        size = (SIZE, SIZE)
        for mode, sample in MODES.items():
            q = sample(truth.occluded, truth.points, frames)
            txy = q["query_points"][0][:, [0, 2, 1]]  # (t, y, x) -> (t, x, y)
            start = time.perf_counter()
            flow = ArrayFlow(forward, backward, skips)
            stages = two_stage.initialise(features, flow, txy, size)
            staged = two_stage.output(two_stage.refine(features, stages), size)[:2]
            seconds["two-stage"] += time.perf_counter() - start
            scale = np.array([predictor.size / SIZE] * 2)
            matched = stages.matched[0].cpu().numpy() / scale, ~stages.seen[0].cpu().numpy()
            initial = two_stage.output(stages.estimate, size)[:2]
            start = time.perf_counter()
            chained = chain_flow(forward, backward, txy)
            points, outside, inconsistent = chained.points, chained.outside, chained.inconsistent
            seconds["dis-chain"] += time.perf_counter() - start
            skipped = chain_flow(forward, backward, txy, skips=skips)
            true_points, true_occluded = q["target_points"][0], q["occluded"][0]
            checked = outside | inconsistent
            predictions = {
                "tapnet": matched,
                "two-stage": staged,
                "two-stage-init": initial,
                "dis-chain": (points, outside),
                "chain+fb": (points, checked),
                "skip-chain": (skipped.points, skipped.occluded),
                "chain+true-vis": (points, true_occluded),
                "true+chain-vis": (true_points, outside),
                "true+fb-vis": (true_points, checked),
            }
            for method, (xy, occluded) in predictions.items():
                results[method][subset][mode].append(
                    compute_tapvid_metrics(
                        q["query_points"],
                        q["occluded"],
                        q["target_points"],
                        occluded[None],
                        xy[None],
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
    p.add_argument("--scenes", choices=("gentle", "hard"), default="gentle")
    p.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    p.add_argument(
        "--refiner", type=Path, default=None, help="refiner weights (default: untrained)"
    )
    p.add_argument("--n24", type=int, default=44, help="24-frame videos")
    p.add_argument("--n100", type=int, default=6, help="100-frame videos")
    p.add_argument("--tracks", type=int, default=10, help="ground-truth tracks per video")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default=None)
    p.add_argument(
        "--skips",
        type=lambda text: tuple(int(k) for k in text.split(",") if k),
        default=SKIP_INTERVALS,
        help="frame intervals of the skip flows (comma-separated; '' for none)",
    )
    args = p.parse_args()
    results = evaluate(args)
    within = "".join(f"{'<' + str(d):>6}" for d in THRESHOLDS)
    print(
        f"{'method':15} {'frames':>6} {'mode':8} {'videos':>6} {'AJ':>7} {'<d_avg':>7} {'OA':>7}"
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
                    f"{method:15} {subset:>6} {mode:8} {len(per_video):6d} "
                    f"{100 * m['average_jaccard']:7.1f} "
                    f"{100 * m['average_pts_within_thresh']:7.1f} "
                    f"{100 * m['occlusion_accuracy']:7.1f}"
                    + "".join(f"{100 * m[f'pts_within_{d}']:6.1f}" for d in THRESHOLDS)
                )


if __name__ == "__main__":
    main()
