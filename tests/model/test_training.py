"""TAP-Net training: augmented clips, the schedule, checkpoints that resume exactly."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from model.checkpoint import load_model
from model.config import TapNetConfig
from model.training import TrainConfig, learning_rate, make_clip, render_scene, train

TINY = TrainConfig(
    model=TapNetConfig(resolution=64, width=0.125),
    steps=3,
    batch_size=1,
    n_frames=5,
    n_queries=4,
    warmup_steps=1,
    scene_reuse=2,
    checkpoint_every=1,
    validate_every=2,
    n_validation=1,
)


def test_clip_points_follow_the_crop() -> None:
    scene = render_scene(10**9, TINY)
    clip = make_clip(scene, TINY, True, np.random.default_rng(0))
    assert clip.frames.shape == (5, 3, 64, 64) and clip.frames.flags.c_contiguous
    assert clip.queries.shape == (4, 3) and clip.points.shape == (4, 5, 2)
    t = clip.queries[:, 0].astype(int)
    # The query is the track's own point at its query frame, visible and inside the crop.
    assert np.allclose(clip.points[np.arange(4), t], clip.queries[:, 1:], atol=1e-3)
    assert not clip.occluded[np.arange(4), t].any()
    outside = np.any((clip.points < 0) | (clip.points >= 64), axis=-1)
    assert clip.occluded[outside].all()


def test_schedule_warms_up_then_decays_to_zero() -> None:
    config = replace(TINY, steps=100, warmup_steps=10, learning_rate=1.0)
    assert learning_rate(0, config) == 0.1 and learning_rate(9, config) == 1.0
    assert learning_rate(55, config) == 0.5 * (1 + np.cos(np.pi * 0.5))
    assert learning_rate(100, config) == 0.0


def test_resumed_run_equals_a_straight_run(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    straight = train(TINY, tmp_path / "a", "cpu")
    train(TINY, tmp_path / "b", "cpu", stop_at=2)
    resumed = train(TINY, tmp_path / "b", "cpu")
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=False)
    assert a["step"] == b["step"] == 3
    for key, value in a["model"].items():
        assert torch.equal(value, b["model"][key]), key
    model, meta = load_model(straight)
    assert meta["step"] == 2 and not model.training
    assert resumed.exists()
