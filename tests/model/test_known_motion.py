"""Inference on video with known motion: after a short training run, the prediction follows it.

It does not lean on the shipped checkpoint (``test_shipped_checkpoint.py`` checks that
one): it trains a small TAP-Net inside the test, for 60 steps on textures that
translate at a known velocity, starting from heads that pick the cost-volume peak (the
backbone is random, so nothing is known about the features before training). It then runs
:class:`model.tapnet.TapNetPredictor` — resizing from 192x192, chunked in time, queries on a
middle frame, so tracking runs backwards too — on textures it has not seen, and requires the
prediction to follow the true motion: far closer than a point that stands still, and closer
than the same network before training.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from model.config import TapNetConfig
from model.losses import tapnet_loss
from model.network import TapNet
from model.tapnet import TapNetPredictor

SIZE, N_FRAMES, N_QUERIES, STEPS = 128, 8, 16, 60
CONFIG = TapNetConfig(resolution=SIZE, width=0.25)


def translating_texture(
    rng: np.random.Generator, size: int, query_frame: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``frames [T, size, size, 3]`` uint8 of a random texture moving 3-5 % of the side per
    frame in a random direction, ``queries [N, 3]`` as ``(t, x, y)`` and the true tracks
    ``[N, T, 2]``."""
    texture = rng.integers(0, 256, (32, 32, 3)).astype(np.uint8)
    texture = cv2.resize(texture, (4 * size, 4 * size), interpolation=cv2.INTER_CUBIC)
    angle, speed = rng.uniform(0, 2 * np.pi), rng.uniform(0.03, 0.05) * size
    velocity = speed * np.array([np.cos(angle), np.sin(angle)])
    origin = 1.5 * size  # the window's corner in the texture at frame 0
    frames = np.stack(
        [
            # A pure translation: cv2's pixel-centre convention needs no half-pixel fix.
            cv2.warpAffine(
                texture,
                np.float32([[1, 0, velocity[0] * t - origin], [0, 1, velocity[1] * t - origin]]),
                (size, size),
                flags=cv2.INTER_LINEAR,
            )
            for t in range(N_FRAMES)
        ]
    )
    xy = rng.uniform(0.2 * size, 0.8 * size, (N_QUERIES, 2))
    tracks = xy[:, None] + velocity * (np.arange(N_FRAMES) - query_frame)[:, None]
    queries = np.concatenate([np.full((N_QUERIES, 1), query_frame), xy], axis=1)
    return frames, queries, tracks


def peak_picking_model() -> TapNet:
    """A random backbone under heads whose softmax sits on the cost volume's peak."""
    torch.manual_seed(0)
    model = TapNet(CONFIG)
    model.heads.pick_cost_peak(60.0)
    return model


def train_on_translations(model: TapNet, steps: int) -> None:
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-3, betas=(0.9, 0.95))
    rng = np.random.default_rng(0)
    model.train()
    for _ in range(steps):
        clips = [translating_texture(rng, SIZE, 0) for _ in range(2)]
        video = torch.tensor(
            np.stack([f.transpose(0, 3, 1, 2) for f, _, _ in clips]), dtype=torch.float32
        )
        queries = torch.tensor(np.stack([q for _, q, _ in clips]), dtype=torch.float32)
        points = torch.tensor(np.stack([p for _, _, p in clips]), dtype=torch.float32)
        occluded = torch.zeros(points.shape[:3], dtype=torch.bool)
        positions, logits = model(video / 127.5 - 1, queries)
        loss, _ = tapnet_loss(positions, logits, points, occluded, CONFIG)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimiser.step()
    model.eval()


def median_errors(model: TapNet) -> tuple[float, float]:
    """Median distance of the prediction, and of a point standing still, from the truth on
    unseen 192x192 clips queried at frame 3."""
    predictor = TapNetPredictor(model=model, chunk_frames=3)
    rng = np.random.default_rng(123)
    errors, still = [], []
    for _ in range(4):
        frames, queries, truth = translating_texture(rng, 192, query_frame=3)
        points, occluded, _ = predictor.predict(frames, queries)
        assert points.shape == (N_QUERIES, N_FRAMES, 2) and occluded.shape == points.shape[:2]
        errors.append(np.linalg.norm(points - truth, axis=-1))
        still.append(np.linalg.norm(queries[:, None, 1:] - truth, axis=-1))
    return float(np.median(errors)), float(np.median(still))


def test_prediction_follows_a_translating_texture_after_training() -> None:
    torch.set_num_threads(1)
    model = peak_picking_model()
    before, still = median_errors(model)
    train_on_translations(model, STEPS)
    after, _ = median_errors(model)
    message = f"median error: trained {after:.1f} px, untrained {before:.1f}, still {still:.1f}"
    assert after < 0.25 * still, message
    assert after < before, message
