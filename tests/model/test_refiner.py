"""The refiner (``model.refiner``): shapes, the zero start returns its input exactly,
gradients reach every parameter, windows sample where they should, and a few training steps
on one tiny batch lower its loss; a weights file loads back as the same refiner."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from model.config import RefinerConfig
from model.refiner import (
    Refiner,
    load_refiner,
    query_windows,
    refiner_loss,
    sample_windows,
    save_refiner,
)

# 64x64 frames, stride 8: an 8x8 feature grid; a narrow network so the tests take seconds.
CONFIG = RefinerConfig(feature_channels=16, resolution=64, radius=2, width=16, iterations=3)
B, N, T = 2, 5, 6


pytestmark = pytest.mark.usefixtures("one_thread")


def _batch(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Unit-norm features ``[B, T, C, 8, 8]``, queries ``[B, N, 3]`` and true positions
    ``[B, N, T, 2]`` (the queries' points, where the features are what they were)."""
    g = torch.Generator().manual_seed(seed)
    features = F.normalize(torch.randn(B, T, CONFIG.feature_channels, 8, 8, generator=g), dim=2)
    xy = 8 + 48 * torch.rand(B, N, 2, generator=g)
    t = torch.randint(0, T, (B, N, 1), generator=g).float()
    return features, torch.cat([t, xy], dim=-1), xy[:, :, None].expand(B, N, T, 2).clone()


def _estimate(truth: torch.Tensor, seed: int = 1) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    positions = truth + 4 * torch.randn(truth.shape, generator=g)
    return positions, torch.randn(B, N, T, generator=g), torch.randn(B, N, T, generator=g)


def _context(seed: int = 2) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(B, N, T, CONFIG.context, generator=g)


def test_windows_sample_cell_centres() -> None:
    features = torch.arange(64.0).view(1, 1, 1, 8, 8)  # the cell's index, one channel
    config = RefinerConfig(feature_channels=1, resolution=64, radius=1)
    positions = torch.tensor([[[[20.0, 28.0]]]])  # the centre of cell (row 3, col 2)
    window = sample_windows(features, positions, config)
    assert window.shape == (1, 1, 1, 9, 1)
    expected = [(3 + dy) * 8 + 2 + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
    assert window.flatten().tolist() == expected
    corner = sample_windows(features, torch.tensor([[[[4.0, 4.0]]]]), config).flatten()
    assert corner[:4].tolist() == [0, 0, 0, 0]  # beyond the image: zero


def test_shapes_and_the_zero_start_returns_the_estimate_exactly() -> None:
    features, queries, truth = _batch()
    estimate = _estimate(truth)
    refiner = Refiner(CONFIG)
    windows = query_windows(features, queries, CONFIG)
    assert windows.shape == (B, N, CONFIG.window, CONFIG.feature_channels)
    out = refiner(features, windows, estimate, _context())
    assert len(out) == CONFIG.iterations
    for positions, occlusion, uncertainty in out:
        assert positions.shape == (B, N, T, 2) and occlusion.shape == uncertainty.shape
        assert torch.equal(positions, estimate[0]) and torch.equal(occlusion, estimate[1])
        assert torch.equal(uncertainty, estimate[2])


def test_gradients_reach_every_parameter() -> None:
    features, queries, truth = _batch()
    refiner = Refiner(CONFIG)
    torch.nn.init.normal_(refiner.out.weight, std=0.1)  # past the zero start: after a step
    out = refiner(features, query_windows(features, queries, CONFIG), _estimate(truth), _context())
    refiner_loss(out, truth, torch.rand(B, N, T) < 0.2, CONFIG).backward()
    for name, p in refiner.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


def test_a_few_steps_on_one_batch_lower_the_loss() -> None:
    torch.manual_seed(0)
    features, queries, truth = _batch()
    occluded = torch.zeros(B, N, T, dtype=torch.bool)
    estimate = _estimate(truth)
    windows = query_windows(features, queries, CONFIG)
    refiner = Refiner(CONFIG)
    optimiser = torch.optim.AdamW(refiner.parameters(), lr=3e-3)
    losses, errors = [], []
    context = _context()
    for _ in range(30):
        out = refiner(features, windows, estimate, context)
        loss = refiner_loss(out, truth, occluded, CONFIG)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(float(loss.detach()))
        errors.append(float((out[-1][0].detach() - truth).norm(dim=-1).mean()))
    assert losses[-1] < 0.7 * losses[0]
    assert errors[-1] < 0.6 * errors[0]  # the positions themselves come closer (px)


def test_a_weights_file_loads_back_as_the_same_refiner(tmp_path) -> None:
    refiner = Refiner(CONFIG)
    torch.nn.init.normal_(refiner.out.weight, std=0.1)
    save_refiner(refiner, tmp_path / "r.pt", {"step": 3}, half=False)
    loaded, meta = load_refiner(tmp_path / "r.pt")
    assert loaded.config == CONFIG and meta == {"step": 3}
    theirs = loaded.state_dict()
    for name, weights in refiner.state_dict().items():
        assert torch.equal(weights, theirs[name]), name
