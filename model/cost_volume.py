"""Cost volume: query features by bilinear sampling, dotted with every frame's features.

Paper, "Cost Volume": ``F_q`` is the feature grid of the query frame sampled bilinearly at
the query point; ``C_qijt = relu(F_q . F_ijt)``. The feature cell ``(row i, col j)`` of a
grid with stride ``s`` covers pixels ``[j s, (j + 1) s) x [i s, (i + 1) s)``, its centre at
``((j + 0.5) s, (i + 0.5) s)`` (DESIGN.md), which is ``grid_sample``'s
``align_corners=False`` convention with ``x_norm = 2 x / W - 1``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def sample_query_features(
    features: torch.Tensor, queries: torch.Tensor, image_size: tuple[int, int]
) -> torch.Tensor:
    """Bilinearly sampled feature of each query point.

    Args:
        features: ``[B, T, D, h, w]`` feature grid.
        queries: ``[B, N, 3]`` as ``(t, x, y)``; ``t`` an integer frame index of ``features``,
            ``(x, y)`` image pixels of a ``image_size = (H, W)`` frame.

    Returns:
        ``[B, N, D]``. Points outside the frame take the nearest border feature.
    """
    b, n = queries.shape[:2]
    height, width = image_size
    frame = queries[..., 0].round().long()  # [B, N]
    grids = features[torch.arange(b, device=features.device)[:, None], frame]  # [B, N, D, h, w]
    xy = queries[..., 1:]
    norm = torch.stack([2 * xy[..., 0] / width - 1, 2 * xy[..., 1] / height - 1], dim=-1)
    sampled = F.grid_sample(
        grids.flatten(0, 1),  # [B * N, D, h, w]
        norm.reshape(b * n, 1, 1, 2),
        mode="bilinear",
        padding_mode="border",
        align_corners=False,
    )  # [B * N, D, 1, 1]
    return sampled.view(b, n, -1)


def cost_volume(features: torch.Tensor, query_features: torch.Tensor) -> torch.Tensor:
    """``relu(F_q . F_ijt)``: features ``[B, T, D, h, w]``, query features ``[B, N, D]`` ->
    ``[B, N, T, h, w]``."""
    return F.relu(torch.einsum("bnd,btdhw->bnthw", query_features, features))
