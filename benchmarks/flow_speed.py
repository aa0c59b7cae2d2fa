"""Flow benchmark: speed and accuracy of every engine, and the size and time of stored flow.

For 256x256, 480p (854x480) and 1080p synthetic video (``scenes.gentle``, exact ground
truth) it prints, per engine and DIS preset, flow fields per second (one direction, frames
already decoded and converted; fastest of three repeats) and the mean end-point error over
pixels visible in both frames. It then runs the real pipeline (``compute_video_flow`` into a
``FlowStore``) at each resolution and prints the time and the bytes stored per frame pair
(both directions), the projected size and time for a 250-frame video, and per resolution the
preset the measurements choose, the most accurate DIS preset whose projected time fits the
two-minute target, next to what the default engine uses.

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

from opticalflow.engines import (
    DEFAULT_ENGINE,
    DIS_PRESETS,
    auto_dis_preset,
    compute_video_flow,
    get_engine,
)
from opticalflow.store import FlowStore
from scenes.gentle import make_video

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


def _frames(height: int, width: int, n_frames: int, **options: object) -> list[np.ndarray]:
    # Rendered up front: only flow and storage are timed.
    return list(make_video(1, n_frames=n_frames, height=height, width=width, **options).frames)


def _pipeline(frames: list[np.ndarray], engine_name: str) -> dict[str, float]:
    """Per frame pair (both directions) through the pipeline: wall seconds (median and
    fastest pair), CPU seconds (all threads, mean) and stored bytes."""
    height, width = frames[0].shape[:2]
    n = len(frames) - 1
    with tempfile.TemporaryDirectory() as tmp:
        store = FlowStore.create(Path(tmp) / "flow.zarr", n, height, width)
        stamps = [time.perf_counter()]
        cpu = time.process_time()
        compute_video_flow(
            frames, get_engine(engine_name), store, lambda _: stamps.append(time.perf_counter())
        )
        cpu = time.process_time() - cpu
        size = store.nbytes_stored()
    per_pair = np.diff(stamps)  # one progress call per pair, the last after mark_complete
    return {
        "median": float(np.median(per_pair)),
        "fastest": float(per_pair.min()),
        "cpu": cpu / n,
        "bytes": size / n,
    }


def _row(name: str, label: str, m: dict[str, float]) -> str:
    return (
        f"{name:<14} {label:<13} {m['median']:7.3f} {m['fastest']:7.3f} {m['cpu']:6.3f} "
        f"{m['bytes'] / 1e6:8.3f} {m['bytes'] * FULL_PAIRS / 1e9:9.3f} "
        f"{m['median'] * FULL_PAIRS:8.1f} {m['fastest'] * FULL_PAIRS:8.1f} "
        f"{m['cpu'] * FULL_PAIRS / 2:6.1f}"
    )


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=3, help="frame pairs per video")
    parser.add_argument("--seeds", type=int, default=2, help="synthetic videos per resolution")
    parser.add_argument("--pipeline-frames", type=int, default=9, help="frames to store")
    args = parser.parse_args()

    print(f"{_load()} (other work on the machine inflates wall times)\n")
    print("== Engines: speed (one direction) and end-point error vs synthetic ground truth ==")
    results = _engine_table(args.pairs, args.seeds)

    print(f"\n== Pipeline: compute_video_flow -> FlowStore, projected to {FULL_PAIRS} pairs ==")
    print(
        f"{'engine':<14} {'video':<13} {'s/pair':>7} {'fastest':>7} {'cpu s':>6} "
        f"{'MB/pair':>8} {'proj. GB':>9} {'proj. s':>8} {'fastest':>8} {'cpu/2':>6}"
    )
    choices = {}
    presets = [name for name in ENGINES if name.startswith("dis-")]
    for label, (height, width) in RESOLUTIONS.items():
        frames = _frames(height, width, args.pipeline_frames)
        fitting = []
        for name in presets:
            m = _pipeline(frames, name)
            print(_row(name, label, m))
            if m["fastest"] * FULL_PAIRS <= TARGET_S:
                fitting.append(name)
        choices[label] = min(fitting, key=lambda n: results[n, label][1], default=None)
    hard = _frames(1080, 1920, args.pipeline_frames, noise_sigma=5.0, jpeg_quality=60)
    print(_row(DEFAULT_ENGINE, "1080p noisy", _pipeline(hard, DEFAULT_ENGINE)))
    print(
        "(per pair: both directions, flow and storage, median and fastest pair; cpu s: all "
        f"threads; proj.: {FULL_PAIRS} pairs, a 250-frame video, from the median and the "
        "fastest pair; cpu/2: its CPU time spread over two cores, what two idle cores would "
        "take at best; 1080p noisy: sensor noise 5 and JPEG quality 60)"
    )
    print(_load())

    print(
        f"\n== Preset choice: the most accurate whose fastest-pair projection fits "
        f"{TARGET_S:.0f} s =="
    )
    for label, (height, width) in RESOLUTIONS.items():
        print(
            f"{label:<9} measured: {choices[label] or 'none'}, "
            f"default engine '{DEFAULT_ENGINE}' uses: dis-{auto_dis_preset(height, width)}"
        )


if __name__ == "__main__":
    main()
