"""TAP-Net inference speed on CPU: frames per second and peak memory of ``TapNetPredictor``.

Two cases from issue 7: a 24-frame 256x256 clip with 30 queries, and a 250-frame 1080p video
with 30 queries, processed ``--chunk`` frames at a time. The 1080p frames are made on demand
(a textured plane translating 3 px per frame, warped from one large texture), as a decoder
would hand them over, so memory stays bounded by the chunk rather than the video. Prints,
per case, the seconds of the fastest of ``--repeats`` runs, frames per second, and the
process's peak resident memory (``ru_maxrss``) after that case.

    .venv/bin/python benchmarks/tapnet_speed.py                 # shipped checkpoint
    .venv/bin/python benchmarks/tapnet_speed.py --threads 2 --checkpoint runs/x/best.pt
"""

from __future__ import annotations

import argparse
import resource
import time

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_CHECKPOINT
from model.tapnet import TapNetPredictor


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


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT))
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--chunk", type=int, default=32, help="frames per backbone pass")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--queries", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    predictor = TapNetPredictor(args.checkpoint, device="cpu", chunk_frames=args.chunk)
    print(
        f"checkpoint {args.checkpoint} (width {predictor.model.config.width}), "
        f"{args.threads} thread(s), chunk {args.chunk} frames, {args.queries} queries"
    )
    print(f"{'case':>16} {'frames':>7} {'seconds':>8} {'frames/s':>9} {'peak RSS MiB':>13}")
    rng = np.random.default_rng(1)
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
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            points, _, _ = predictor.predict(frames, queries)
            best = min(best, time.perf_counter() - start)
        assert points.shape == (args.queries, n_frames, 2)
        print(
            f"{name:>16} {n_frames:>7} {best:>8.2f} {n_frames / best:>9.1f} {peak_rss_mib():>13.0f}"
        )


if __name__ == "__main__":
    main()
