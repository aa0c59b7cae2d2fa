"""TAP-Net loss: Huber on visible positions at the 4 px threshold, occlusion BCE."""

from __future__ import annotations

import math

import pytest
import torch

from model.config import TapNetConfig
from model.losses import huber, tapnet_loss

CONFIG = TapNetConfig()


def test_huber_is_quadratic_below_the_threshold_and_linear_above() -> None:
    d = torch.tensor([0.0, 0.5, 2.0])
    assert huber(d, 1.0).tolist() == [0.0, 0.125, 1.5]


def test_position_term_counts_visible_points_in_minus_one_one_units() -> None:
    gt = torch.zeros(1, 1, 2, 2)
    pred = torch.tensor([[[[3.0, 4.0], [100.0, 0.0]]]])  # 5 px off, then 100 px (occluded)
    occluded = torch.tensor([[[False, True]]])
    logits = torch.tensor([[[-5.0, 5.0]]])  # right
    loss, parts = tapnet_loss(pred, logits, gt, occluded, CONFIG)
    distance, delta = 5 / 128, 4 / 128  # 4 px at 256x256 is 1/32
    assert parts["position"] == pytest.approx(delta * (distance - delta / 2))
    assert parts["occlusion"] == pytest.approx(math.log1p(math.exp(-5)), rel=1e-5)
    assert float(loss) == pytest.approx(100 * parts["position"] + parts["occlusion"], rel=1e-6)


def test_perfect_positions_cost_nothing() -> None:
    gt = torch.rand(2, 3, 4, 2) * 256
    _, parts = tapnet_loss(gt, torch.zeros(2, 3, 4), gt, torch.zeros(2, 3, 4, dtype=bool), CONFIG)
    assert parts["position"] == 0.0
