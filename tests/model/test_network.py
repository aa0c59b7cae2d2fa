"""TAP-Net architecture: shapes, the soft argmax, the temporal shift, gradient flow."""

from __future__ import annotations

import pytest
import torch

from model.backbone import temporal_shift
from model.config import TapNetConfig
from model.cost_volume import cost_volume, sample_query_features
from model.heads import soft_argmax
from model.losses import tapnet_loss
from model.network import TapNet

TINY = TapNetConfig(resolution=64, width=0.125)


def _queries(n: int, n_frames: int, size: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    t = torch.randint(0, n_frames, (1, n, 1), generator=g).float()
    return torch.cat([t, torch.rand(1, n, 2, generator=g) * size], dim=-1)  # [1, N, 3]


def test_published_config_is_the_default() -> None:
    config = TapNetConfig()
    assert (config.resolution, config.stride, config.feature_channels) == (256, 8, 256)
    assert config.shift_units == 2 and config.shift_fraction == 1 / 8
    assert config.soft_argmax_radius == 5 and config.huber_delta_px == 4
    assert TapNetConfig.from_dict(config.to_dict()) == config


def test_forward_shapes_and_unit_features() -> None:
    torch.manual_seed(0)
    model = TapNet(TINY)
    video = torch.rand(2, 5, 3, 64, 64) * 2 - 1
    queries = torch.cat([_queries(3, 5, 64), _queries(3, 5, 64, seed=1)])
    features = model.features(video)
    assert features.shape == (2, 5, TINY.feature_channels, 8, 8)
    assert torch.allclose(features.norm(dim=2), torch.ones(2, 5, 8, 8), atol=1e-5)
    positions, logits = model(video, queries)
    assert positions.shape == (2, 3, 5, 2) and logits.shape == (2, 3, 5)
    assert positions.min() >= 0 and positions.max() <= 64


def test_soft_argmax_of_a_single_peak_is_its_cell_centre() -> None:
    heatmap = torch.zeros(1, 8, 8)
    heatmap[0, 2, 5] = 1.0  # row 2, col 5
    assert soft_argmax(heatmap, 5.0, 8).tolist() == [[(5 + 0.5) * 8, (2 + 0.5) * 8]]


def test_soft_argmax_averages_near_the_argmax_only() -> None:
    heatmap = torch.zeros(1, 16, 16)
    heatmap[0, 4, 4] = 0.4  # argmax
    heatmap[0, 4, 6] = 0.2  # 2 cells away: averaged
    heatmap[0, 4, 9] = 0.3  # exactly 5 cells away: outside (strict)
    heatmap[0, 14, 14] = 0.1  # far: outside
    x = (0.4 * 4.5 + 0.2 * 6.5) / 0.6 * 2
    assert torch.allclose(soft_argmax(heatmap, 5.0, 2), torch.tensor([[x, 4.5 * 2]]))


def test_temporal_shift_moves_an_eighth_each_way_with_zero_padding() -> None:
    b, t, c = 2, 4, 16
    x = torch.arange(b * t * c, dtype=torch.float32).view(b * t, c, 1, 1).expand(-1, -1, 3, 3)
    out = temporal_shift(x, t, 1 / 8).view(b, t, c, 3, 3)
    x = x.reshape(b, t, c, 3, 3)
    assert torch.equal(out[:, 1:, :2], x[:, :-1, :2])  # forward in time
    assert torch.equal(out[:, :-1, 2:4], x[:, 1:, 2:4])  # backward in time
    assert torch.equal(out[:, 0, :2], torch.zeros(b, 2, 3, 3))
    assert torch.equal(out[:, -1, 2:4], torch.zeros(b, 2, 3, 3))
    assert torch.equal(out[:, :, 4:], x[:, :, 4:])


def test_only_the_first_two_units_shift_so_a_frame_sees_two_neighbours_each_way() -> None:
    torch.manual_seed(0)
    model = TapNet(TINY).eval()  # eval: batch norm does not mix frames
    shifts = [unit.shift_fraction for unit in model.backbone.units]
    assert shifts == [1 / 8, 1 / 8] + [None] * 6
    video = torch.rand(1, 9, 3, 64, 64)
    changed = video.clone()
    changed[:, 4] += 0.5
    with torch.no_grad():
        delta = (model.features(video) - model.features(changed)).abs().amax(dim=(0, 2, 3, 4))
    assert (delta[2:7] > 1e-6).all() and (delta[[0, 1, 7, 8]] == 0).all()


def test_query_features_and_cost_volume() -> None:
    features = torch.nn.functional.normalize(torch.randn(1, 3, 4, 8, 8), dim=2)
    # The centre of cell (row 3, col 6) of a 64x64 frame at stride 8: (52, 28).
    queries = torch.tensor([[[1.0, 52.0, 28.0]]])
    sampled = sample_query_features(features, queries, (64, 64))
    assert torch.allclose(sampled[0, 0], features[0, 1, :, 3, 6], atol=1e-6)
    cost = cost_volume(features, sampled)
    assert cost.shape == (1, 1, 3, 8, 8) and cost.min() >= 0
    assert cost[0, 0, 1, 3, 6] == pytest.approx(1.0, abs=1e-5)


def test_gradient_reaches_every_parameter() -> None:
    torch.manual_seed(0)
    model = TapNet(TINY)
    video = torch.rand(1, 4, 3, 64, 64) * 2 - 1
    queries = _queries(6, 4, 64)
    points = torch.rand(1, 6, 4, 2) * 64
    occluded = torch.rand(1, 6, 4) < 0.3
    loss, _ = tapnet_loss(*model(video, queries), points, occluded, TINY)
    loss.backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.any()]
    assert missing == []
