"""Per-frame track prediction from a cost-volume slice (paper, "Track Prediction").

Every (query, frame) cost slice ``[h, w]`` goes through a 3x3 conv (16) + ReLU, then

- **position**: a 3x3 conv to one channel, a spatial softmax and the paper's soft argmax:
  the softmax-weighted mean of the grid cell centres within ``radius`` cells (Euclidean,
  strict ``<``) of the argmax cell (its eq. 1);
- **occlusion**: a stride-2 3x3 conv (32) + ReLU, the spatial mean, a linear layer (16),
  ReLU and a linear layer to one logit (positive = occluded).

No normalisation layers here (appendix: no batch norm in or after the cost volume).

:meth:`TrackHeads.pick_cost_peak` is an optional starting point (not in the paper): the
position branch then begins as a softmax on the cost volume itself, so from the first step
the prediction is the best feature match and training shapes the features around it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from model.config import TapNetConfig


def cell_centres(height: int, width: int, stride: int, device: torch.device) -> torch.Tensor:
    """``[h, w, 2]`` image coordinates ``(x, y)`` of the centres of an ``h x w`` grid of
    ``stride``-pixel cells: cell ``(row i, col j)`` at ``((j + 0.5) s, (i + 0.5) s)``."""
    ys = (torch.arange(height, device=device, dtype=torch.float32) + 0.5) * stride
    xs = (torch.arange(width, device=device, dtype=torch.float32) + 0.5) * stride
    grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([grid_x, grid_y], dim=-1)


def soft_argmax(heatmap: torch.Tensor, radius: float, stride: int) -> torch.Tensor:
    """The paper's soft argmax of softmax probabilities.

    Args:
        heatmap: ``[M, h, w]`` probabilities (a spatial softmax; each map sums to 1).
        radius: cells, Euclidean, strict: a cell counts when its distance to the argmax
            cell is ``< radius``.
        stride: pixels per cell.

    Returns:
        ``[M, 2]`` as ``(x, y)`` image pixels: the probability-weighted mean cell centre
        within ``radius`` of the argmax (ties: the first cell in row-major order).
    """
    m, h, w = heatmap.shape
    flat_argmax = heatmap.flatten(1).argmax(dim=1)  # [M]
    arg_row = (flat_argmax // w).float()[:, None, None]
    arg_col = (flat_argmax % w).float()[:, None, None]
    rows = torch.arange(h, device=heatmap.device, dtype=torch.float32)[None, :, None]
    cols = torch.arange(w, device=heatmap.device, dtype=torch.float32)[None, None, :]
    near = (rows - arg_row) ** 2 + (cols - arg_col) ** 2 < radius**2  # [M, h, w]
    weights = heatmap * near
    centres = cell_centres(h, w, stride, heatmap.device)  # [h, w, 2]
    total = weights.sum(dim=(1, 2)).clamp_min(torch.finfo(heatmap.dtype).tiny)  # [M]
    return torch.einsum("mhw,hwc->mc", weights, centres) / total[:, None]


class TrackHeads(nn.Module):
    """Cost volume ``[B, N, T, h, w]`` -> positions ``[B, N, T, 2]`` as ``(x, y)`` image
    pixels and occlusion logits ``[B, N, T]`` (positive = occluded)."""

    def __init__(self, config: TapNetConfig) -> None:
        super().__init__()
        self.radius = config.soft_argmax_radius
        self.stride = config.stride
        self.shared = nn.Conv2d(1, config.head_channels, 3, 1, 1)
        # No bias: a constant added before the spatial softmax changes nothing.
        self.position = nn.Conv2d(config.head_channels, 1, 3, 1, 1, bias=False)
        self.occlusion_conv = nn.Conv2d(
            config.head_channels, config.occlusion_conv_channels, 3, 2, 1
        )
        self.occlusion_hidden = nn.Linear(config.occlusion_conv_channels, config.occlusion_hidden)
        self.occlusion_out = nn.Linear(config.occlusion_hidden, 1)

    def forward(self, cost: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``cost`` ``[B, N, T, h, w]`` -> ``(positions [B, N, T, 2], logits [B, N, T])``."""
        b, n, t, h, w = cost.shape
        x = F.relu(self.shared(cost.reshape(b * n * t, 1, h, w)))  # [BNT, 16, h, w]
        logits = self.position(x).flatten(1)  # [BNT, h * w]
        heatmap = logits.softmax(dim=1).view(-1, h, w)  # [BNT, h, w]
        positions = soft_argmax(heatmap, self.radius, self.stride)  # [BNT, 2]
        occ = F.relu(self.occlusion_conv(x)).mean(dim=(2, 3))  # [BNT, 32]
        occ = self.occlusion_out(F.relu(self.occlusion_hidden(occ)))  # [BNT, 1]
        return positions.view(b, n, t, 2), occ.view(b, n, t)

    @torch.no_grad()
    def pick_cost_peak(self, sharpness: float) -> None:
        """Make the position branch ``softmax(sharpness * cost)``: channel 0 of the shared
        conv copies the cost slice, the position conv reads only that channel. The other
        shared channels and the occlusion branch keep their weights and stay trainable."""
        self.shared.weight[0].zero_()
        self.shared.weight[0, 0, 1, 1] = 1.0
        self.shared.bias[0] = 0.0
        self.position.weight.zero_()
        self.position.weight[0, 0, 1, 1] = sharpness
