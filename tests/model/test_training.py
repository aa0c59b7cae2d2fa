"""TAP-Net training: augmented clips, the schedule, checkpoints that resume exactly."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from model.checkpoint import load_model, save_weights
from model.config import TapNetConfig
from model.losses import tapnet_loss
from model.network import TapNet
from model.training import (
    TRAIN_SEED_BASE,
    TrainConfig,
    collate,
    initial_model,
    learning_rate,
    make_clip,
    render_scene,
    train,
)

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
    final, meta = load_model(tmp_path / "a" / "last.pt")  # a state file: its network
    assert meta == {"step": 3}
    for key, value in a["model"].items():
        assert torch.equal(final.state_dict()[key], value), key


def test_a_tiny_training_run_reduces_the_loss(tmp_path: Path) -> None:
    """A few steps on one tiny scene (every clip a fresh crop of it) must lower the loss on
    that scene's un-augmented clip, from the run's own initialisation."""
    torch.set_num_threads(1)
    config = replace(
        TINY, steps=12, scene_reuse=12, n_queries=8, validate_every=12, learning_rate=3e-3
    )
    clip = make_clip(render_scene(TRAIN_SEED_BASE, config), config, False, np.random.default_rng(5))
    video, queries, points, occluded = collate([clip], torch.device("cpu"))

    def loss_of(model: TapNet) -> float:
        model.eval()
        with torch.no_grad():
            positions, logits = model(video, queries)
        return float(tapnet_loss(positions, logits, points, occluded, config.model)[0])

    before = loss_of(initial_model(config))
    train(config, tmp_path, "cpu")
    trained = TapNet(config.model)
    trained.load_state_dict(torch.load(tmp_path / "last.pt", weights_only=False)["model"])
    after = loss_of(trained)
    assert after < 0.9 * before, f"loss {before:.3f} -> {after:.3f}"


def test_a_run_starts_from_a_lower_resolution_runs_weights(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    low = train(TINY, tmp_path / "low", "cpu")
    full = replace(TINY, model=replace(TINY.model, resolution=96), init_weights=str(low))
    started = initial_model(full)
    for key, value in load_model(low)[0].state_dict().items():
        assert torch.equal(started.state_dict()[key], value), key
    assert train(replace(full, steps=1), tmp_path / "full", "cpu").exists()
    wider = replace(full, model=replace(full.model, width=0.25))
    with pytest.raises(ValueError, match="more than the resolution"):
        initial_model(wider)


def test_position_head_starts_on_the_cost_peak() -> None:
    """A fresh run's heatmap is softmax(sharpness * cost): its argmax is the cost's."""
    model = initial_model(TINY)
    cost = torch.rand(1, 3, 2, 8, 8)
    x = torch.relu(model.heads.shared(cost.reshape(6, 1, 8, 8)))
    logits = model.heads.position(x)[:, 0]
    assert torch.allclose(logits, TINY.head_init_sharpness * cost.reshape(6, 8, 8), atol=1e-5)


def test_saved_weights_load_back_as_the_same_network(tmp_path: Path) -> None:
    torch.manual_seed(1)
    model = TapNet(TINY.model)
    save_weights(model, tmp_path / "full.pt", {"step": 7}, half=False)
    save_weights(model, tmp_path / "half.pt")
    full, meta = load_model(tmp_path / "full.pt")
    half, _ = load_model(tmp_path / "half.pt")
    assert meta == {"step": 7} and full.config == model.config
    for key, value in model.state_dict().items():
        assert torch.equal(full.state_dict()[key], value), key
        loaded = half.state_dict()[key]
        assert loaded.dtype == value.dtype, key  # float16 on disk, float32 again in memory
        assert torch.allclose(loaded, value, rtol=1e-3, atol=1e-4), key
