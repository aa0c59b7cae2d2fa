"""Tracker inference speed on CPU: seconds, frames per second and peak memory.

Two cases from issues 7 and 13: a 24-frame 256x256 clip with 30 queries, and a 250-frame
1080p video with 30 queries. ``--predictor tapnet`` times ``model.tapnet.TapNetPredictor``
alone; ``--predictor two-stage`` (default) times ``model.two_stage.TwoStagePredictor``, what
the service's pre-labels run, on the video's flow as the service stores it: DIS flow of both
directions in a ``opticalflow.store.FlowStore``, computed once before the timing (as ingest
does; the seconds it took are printed apart) and read by the predictor as it needs it. The
1080p frames are made on demand (a textured plane translating 3 px per frame, warped from
one large texture), as a decoder would hand them over, and that time is included. Prints,
per case, the seconds of the fastest of ``--repeats`` runs (one for 1080p), the CPU seconds
of the process in the least costly run (every thread's; a figure that load from other work
inflates less than the wall clock), frames per second and the process's peak resident
memory (``ru_maxrss``) after that case: run one predictor per process to read its own peak.

    .venv/bin/python benchmarks/tapnet_speed.py                       # two-stage, shipped
    .venv/bin/python benchmarks/tapnet_speed.py --predictor tapnet --threads 2
    .venv/bin/python benchmarks/tapnet_speed.py --flow-dir /tmp/flow  # keep the flow stores
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_CHECKPOINT
from model.tapnet import TapNetPredictor
from model.two_stage import TwoStagePredictor
from opticalflow.engines import DEFAULT_ENGINE, compute_video_flow, get_engine
from opticalflow.store import FlowStore


class TranslatingVideo:
    """``[T, H, W, 3]`` uint8 frames on demand: a smooth random texture moving ``speed`` px
    per frame to the right and half that down."""

    def __init__(self, n_frames: int, height: int, width: int, speed: float = 3.0) -> None:
        rng = np.random.default_rng(0)
        margin = int(speed * n_frames) + 8
        small = rng.integers(0, 256, ((height + margin) // 16, (width + margin) // 16, 3))
        self.texture = cv2.resize(
            small.astype(np.uint8), (width + margin, height + margin), interpolation=cv2.INTER_CUBIC
        )
        self.shape = (n_frames, height, width, 3)
        self.speed = speed

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, index: slice) -> np.ndarray:
        _, height, width, _ = self.shape
        frames = []
        for t in range(*index.indices(self.shape[0])):
            shift = np.float32([[1, 0, -self.speed * t], [0, 1, -0.5 * self.speed * t]])
            frames.append(cv2.warpAffine(self.texture, shift, (width, height)))
        return np.stack(frames)


def stored_flow(video: TranslatingVideo, folder: Path) -> tuple[FlowStore, float]:
    """The video's flow in a store under ``folder`` (computed unless already there) and the
    seconds computing it took (0 when reused)."""
    n_frames, height, width, _ = video.shape
    path = folder / f"flow-{n_frames}x{height}x{width}-{DEFAULT_ENGINE}.zarr"
    if path.exists():
        try:
            return FlowStore.open(path), 0.0
        except Exception:  # half-written by an interrupted run: compute it again
            pass
    began = time.perf_counter()
    store = FlowStore.create(path, n_frames - 1, height, width, overwrite=True)
    frames = (video[t : t + 1][0] for t in range(n_frames))
    compute_video_flow(frames, get_engine(DEFAULT_ENGINE), store)
    return FlowStore.open(path), time.perf_counter() - began


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--predictor", choices=("two-stage", "tapnet"), default="two-stage")
    parser.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT))
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--chunk", type=int, default=32, help="frames per backbone pass")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--queries", type=int, default=30)
    parser.add_argument("--flow-dir", type=Path, default=None, help="keep flow stores here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    tapnet = TapNetPredictor(args.checkpoint, device="cpu", chunk_frames=args.chunk)
    two_stage = TwoStagePredictor(tapnet) if args.predictor == "two-stage" else None
    print(
        f"{args.predictor}: checkpoint {args.checkpoint} (width {tapnet.model.config.width}), "
        f"{args.threads} thread(s), chunk {args.chunk} frames, {args.queries} queries"
        + (f", stored {DEFAULT_ENGINE!r} flow" if two_stage else "")
    )
    print(
        f"{'case':>16} {'frames':>7} {'seconds':>8} {'CPU s':>7} {'frames/s':>9} "
        f"{'peak RSS MiB':>13}"
    )
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.flow_dir or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for name, (n_frames, height, width), repeats in (
            ("24 x 256x256", (24, 256, 256), args.repeats),
            ("250 x 1080p", (250, 1080, 1920), 1),
        ):
            video = TranslatingVideo(n_frames, height, width)
            frames = video[0:n_frames] if n_frames * height * width < 10**7 else video
            queries = np.column_stack(
                [
                    rng.integers(0, n_frames, args.queries),
                    rng.uniform(0, width, args.queries),
                    rng.uniform(0, height, args.queries),
                ]
            )
            flow = None
            if two_stage is not None:
                flow, flow_s = stored_flow(video, folder)
                if flow_s:
                    print(f"{'':>16} (its flow computed and stored first in {flow_s:.1f} s)")
            best, cpu = float("inf"), float("inf")
            for _ in range(repeats):
                start, cpu_start = time.perf_counter(), time.process_time()
                if two_stage is not None:
                    points, _, _ = two_stage.predict(frames, queries, flow)
                else:
                    points, _, _ = tapnet.predict(frames, queries)
                best = min(best, time.perf_counter() - start)
                cpu = min(cpu, time.process_time() - cpu_start)
            assert points.shape == (args.queries, n_frames, 2)
            print(
                f"{name:>16} {n_frames:>7} {best:>8.2f} {cpu:>7.2f} {n_frames / best:>9.1f} "
                f"{peak_rss_mib():>13.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
