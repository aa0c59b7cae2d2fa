"""TAP-Net loss (paper eq. 2 and its implementation appendix).

``L = position_weight * mean_visible huber(|p - p_gt|) + occlusion_weight * mean BCE(o)``

Positions are rescaled to ``[-1, 1]`` (pixels divided by ``resolution / 2``) before the
Euclidean distance, and the Huber threshold is ``huber_delta_px / (resolution / 2)`` (1/32:
4 px at 256x256). The paper's eq. 2 writes ``lambda`` on the cross-entropy, while its
appendix explains ``lambda = 100`` by the Huber term being much smaller than the
cross-entropy; we read that as weighting the Huber term by 100 (``position_weight``) and
the cross-entropy by 1. Both terms are means (over visible points, and over all points) so
the weighting does not depend on the batch, query or frame count.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from model.config import TapNetConfig


def huber(distance: torch.Tensor, delta: float) -> torch.Tensor:
    """Huber of non-negative distances: ``d^2 / 2`` below ``delta``, ``delta (d - delta/2)``
    above."""
    return torch.where(distance < delta, 0.5 * distance**2, delta * (distance - 0.5 * delta))


def tapnet_loss(
    positions: torch.Tensor,
    occlusion_logits: torch.Tensor,
    gt_points: torch.Tensor,
    gt_occluded: torch.Tensor,
    config: TapNetConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The training loss and its parts.

    Args:
        positions: ``[B, N, T, 2]`` predicted ``(x, y)`` pixels at the model resolution.
        occlusion_logits: ``[B, N, T]`` (positive = occluded).
        gt_points: ``[B, N, T, 2]`` ground truth ``(x, y)`` pixels.
        gt_occluded: ``[B, N, T]`` bool.

    Returns:
        the scalar loss and ``{"position": ..., "occlusion": ...}`` (unweighted floats).
    """
    half = config.resolution / 2
    visible = (~gt_occluded).float()
    distance = torch.linalg.vector_norm((positions - gt_points) / half, dim=-1)  # [B, N, T]
    position = (
        huber(distance, config.huber_delta_px / half) * visible
    ).sum() / visible.sum().clamp_min(1.0)
    occlusion = F.binary_cross_entropy_with_logits(occlusion_logits, gt_occluded.float())
    loss = config.position_weight * position + config.occlusion_weight * occlusion
    return loss, {"position": float(position.detach()), "occlusion": float(occlusion.detach())}
