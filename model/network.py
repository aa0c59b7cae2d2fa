"""TAP-Net: features, cost volume, per-frame heads (paper, "TAP-Net").

``forward`` reads like the algorithm: a TSM-ResNet-18 feature grid for every frame, the
query features sampled bilinearly at the query points, the ReLU'd dot product with every
frame's features, and the per-frame position and occlusion heads. The two halves are also
exposed separately (:meth:`TapNet.features`, :meth:`TapNet.track`) so ``model.tapnet`` can
compute features in temporal chunks.
"""

from __future__ import annotations

import torch
from torch import nn

from model.backbone import TSMResNet18
from model.config import TapNetConfig
from model.cost_volume import cost_volume, sample_query_features
from model.heads import TrackHeads


class TapNet(nn.Module):
    """Video and query points -> tracks and occlusion logits at the model's resolution."""

    def __init__(self, config: TapNetConfig | None = None) -> None:
        super().__init__()
        self.config = config or TapNetConfig()
        self.backbone = TSMResNet18(self.config)
        self.heads = TrackHeads(self.config)

    def features(self, video: torch.Tensor) -> torch.Tensor:
        """``video`` ``[B, T, 3, H, W]`` float in [-1, 1] -> ``[B, T, D, H / 8, W / 8]``."""
        return self.backbone(video)

    def track(
        self, features: torch.Tensor, query_features: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Features ``[B, T, D, h, w]`` and query features ``[B, N, D]`` -> positions
        ``[B, N, T, 2]`` as ``(x, y)`` pixels and occlusion logits ``[B, N, T]``."""
        return self.heads(cost_volume(features, query_features))

    def forward(
        self, video: torch.Tensor, queries: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Track every query through the clip.

        Args:
            video: ``[B, T, 3, H, W]`` float in [-1, 1], ``H = W = config.resolution``.
            queries: ``[B, N, 3]`` as ``(t, x, y)``, ``t`` a frame index, ``(x, y)`` pixels.

        Returns:
            positions ``[B, N, T, 2]`` as ``(x, y)`` pixels and occlusion logits
            ``[B, N, T]`` (positive = occluded).
        """
        features = self.features(video)
        query_features = sample_query_features(features, queries, video.shape[-2:])
        return self.track(features, query_features)
