"""Flow benchmark: speed and accuracy of every engine, and the size and time of stored flow.

For 256x256, 480p (854x480) and 1080p synthetic video (``assist.synthetic``, exact ground
truth) it prints, per engine and DIS preset, flow fields per second (one direction, frames
already decoded and converted; fastest of three repeats) and the mean end-point error over
pixels visible in both frames. It then runs the real pipeline (``compute_video_flow`` into a
``FlowStore``) on 1080p video and prints the median time and the bytes stored per frame pair
(both directions), the projected size and time for a 250-frame 1080p video, and the preset
the measurements choose: the most accurate DIS preset whose projected time fits the
two-minute target.

    .venv/bin/python benchmarks/flow_speed.py            # a few minutes on two cores
    .venv/bin/python benchmarks/flow_speed.py --pairs 2  # quicker, noisier
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from assist.flow import DEFAULT_ENGINE, DIS_PRESETS, compute_video_flow, get_engine
from assist.flow_store import FlowStore
from assist.synthetic import make_video

RESOLUTIONS = {"256x256": (256, 256), "480p": (480, 854), "1080p": (1080, 1920)}
ENGINES = [f"dis-{p}" for p in DIS_PRESETS] + ["farneback"]
FULL_PAIRS = 249  # a 250-frame video
TARGET_S = 120.0
REPEATS = 3  # timings keep the fastest repeat: other work on a shared machine only adds


def _pairs(height: int, width: int, n_pairs: int, seeds: int) -> list[tuple]:
    """``n_pairs`` frame pairs per seed, spread over 40-frame videos, with true flow."""
    out = []
    for seed in range(seeds):
        video = make_video(seed, n_frames=40, height=height, width=width)
        for t in np.linspace(4, 34, n_pairs).astype(int):
            truth, occluded = video.true_flow(int(t), int(t) + 1)
            out.append((video.frame(int(t)), video.frame(int(t) + 1), truth, occluded))
    return out


def _engine_table(n_pairs: int, seeds: int) -> dict[tuple[str, str], tuple[float, float]]:
    """(engine, resolution) -> (fields per second, mean EPE px); prints the table."""
    results = {}
    print(f"{'engine':<14} {'resolution':<9} {'fields/s':>9} {'ms/field':>9} {'EPE px':>7}")
    for label, (height, width) in RESOLUTIONS.items():
        pairs = _pairs(height, width, n_pairs, seeds)
        for name in ENGINES:
            engine = get_engine(name)
            seconds, errors = 0.0, []
            for a, b, truth, occluded in pairs:
                pa, pb = engine.prepare(a), engine.prepare(b)
                times = []
                for _ in range(REPEATS):
                    start = time.perf_counter()
                    flow = engine.compute_prepared(pa, pb)
                    times.append(time.perf_counter() - start)
                seconds += min(times)
                errors.append(np.linalg.norm(flow - truth, axis=-1)[~occluded].mean())
            rate, epe = len(pairs) / seconds, float(np.mean(errors))
            results[name, label] = (rate, epe)
            print(f"{name:<14} {label:<9} {rate:9.1f} {1000 / rate:9.1f} {epe:7.3f}")
    return results


def _pipeline(engine_name: str, n_frames: int, **options: object) -> tuple[float, float, float]:
    """Wall seconds (median over pairs), CPU seconds (all threads, mean) and stored bytes per
    1080p frame pair (both directions) through the pipeline."""
    video = make_video(1, n_frames=n_frames, height=1080, width=1920, **options)
    frames = list(video.iter_frames())  # rendered up front: only flow and storage are timed
    with tempfile.TemporaryDirectory() as tmp:
        store = FlowStore.create(Path(tmp) / "flow.zarr", n_frames - 1, 1080, 1920)
        stamps = [time.perf_counter()]
        cpu = time.process_time()
        compute_video_flow(
            frames, get_engine(engine_name), store, lambda _: stamps.append(time.perf_counter())
        )
        cpu = time.process_time() - cpu
        size = store.nbytes_stored()
    n = n_frames - 1
    # One progress call per pair (the last after mark_complete): per-pair wall times.
    return float(np.median(np.diff(stamps))), cpu / n, size / n


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=3, help="frame pairs per video")
    parser.add_argument("--seeds", type=int, default=2, help="synthetic videos per resolution")
    parser.add_argument("--pipeline-frames", type=int, default=9, help="1080p frames to store")
    args = parser.parse_args()

    print(f"{_load()} (other work on the machine inflates wall times)\n")
    print("== Engines: speed (one direction) and end-point error vs synthetic ground truth ==")
    results = _engine_table(args.pairs, args.seeds)

    print(
        f"\n== Pipeline: compute_video_flow -> FlowStore, 1080p, projected to {FULL_PAIRS} pairs =="
    )
    print(
        f"{'engine':<14} {'video':<13} {'s/pair':>7} {'cpu s':>6} {'MB/pair':>8} "
        f"{'proj. GB':>9} {'proj. s':>8}"
    )
    projected = {}
    cases = [(name, "synthetic", {}) for name in ENGINES if name.startswith("dis-")]
    cases.append((DEFAULT_ENGINE, "noisy+JPEG60", {"noise_sigma": 5.0, "jpeg_quality": 60}))
    for name, label, options in cases:
        seconds, cpu, size = _pipeline(name, args.pipeline_frames, **options)
        if not options:
            projected[name] = seconds * FULL_PAIRS
        print(
            f"{name:<14} {label:<13} {seconds:7.3f} {cpu:6.3f} {size / 1e6:8.3f} "
            f"{size * FULL_PAIRS / 1e9:9.3f} {seconds * FULL_PAIRS:8.1f}"
        )
    print(
        "(per pair: both directions, flow and storage; cpu s: all threads; proj.: "
        f"{FULL_PAIRS} pairs, a 250-frame 1080p video)\n{_load()}"
    )

    fits = [name for name in projected if projected[name] <= TARGET_S]
    if fits:
        mean_epe = {n: np.mean([results[n, r][1] for r in RESOLUTIONS]) for n in fits}
        chosen = min(fits, key=mean_epe.__getitem__)
        print(
            f"\nMost accurate DIS preset within {TARGET_S:.0f} s for 250 frames of 1080p: "
            f"{chosen} (mean EPE {mean_epe[chosen]:.3f} px over the three resolutions); "
            f"the default engine is {DEFAULT_ENGINE}."
        )
    else:
        print(
            f"\nNo DIS preset fits {TARGET_S:.0f} s on this machine now; default {DEFAULT_ENGINE}."
        )


if __name__ == "__main__":
    main()
