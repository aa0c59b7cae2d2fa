"""TapNetPredictor (``model.tapnet``): shapes, the resize round trip, chunked == unchunked."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from model.config import TapNetConfig
from model.network import TapNet
from model.tapnet import TapNetPredictor

# 64x64 input, stride 8: an 8x8 grid, and 64 feature channels = one per cell.
CONFIG = TapNetConfig(resolution=64, width=0.25)


class OneHotCells(nn.Module):
    """A stand-in backbone whose feature at cell ``(i, j)`` is the one-hot vector of index
    ``8 i + j`` in every frame, so a query's cost volume peaks at its own cell."""

    def forward(self, video: torch.Tensor) -> torch.Tensor:
        b, t = video.shape[:2]
        eye = torch.eye(64).view(64, 8, 8)
        return eye.expand(b, t, 64, 8, 8)


def _peak_picker() -> TapNet:
    """TAP-Net with the one-hot backbone and heads that put the softmax on the cost peak."""
    model = TapNet(CONFIG)
    model.backbone = OneHotCells()
    model.heads.pick_cost_peak(60.0)
    return model


def test_positions_come_back_in_image_coordinates() -> None:
    height, width = 48, 160  # not square: x and y scale differently
    frames = np.zeros((3, height, width, 3), np.uint8)
    # Centres of model cells (col 5, row 2) and (col 0, row 7), in image pixels.
    cells = np.array([[5, 2], [0, 7]])
    xy = (cells + 0.5) * 8 * np.array([width / 64, height / 64])
    queries = np.array([[1, *xy[0]], [2, *xy[1]]])
    points, occluded, confidence = TapNetPredictor(model=_peak_picker()).predict(frames, queries)
    assert points.shape == (2, 3, 2) and occluded.shape == confidence.shape == (2, 3)
    assert occluded.dtype == np.bool_ and confidence.dtype == np.float32
    assert np.allclose(points, xy[:, None, :], atol=1e-3)


def test_chunked_equals_unchunked() -> None:
    torch.manual_seed(0)
    model = TapNet(TapNetConfig(resolution=64, width=0.125))
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (11, 40, 50, 3), dtype=np.uint8)
    # Queries in the first chunk and later ones, then only in later chunks (the features
    # of the first query chunk are kept for the second pass).
    for queries in (
        np.array([[0, 10.0, 5.0], [4, 49.0, 39.0], [10, 25.0, 20.0]]),
        np.array([[7, 10.0, 5.0], [4, 49.0, 39.0]]),
    ):
        whole = TapNetPredictor(model=model, chunk_frames=64).predict(frames, queries)
        chunked = TapNetPredictor(model=model, chunk_frames=3).predict(frames, queries)
        for a, b in zip(whole, chunked, strict=True):
            assert np.allclose(a, b, atol=1e-4)
