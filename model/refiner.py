"""The refiner of two-stage tracking, after TAPIR's refinement stage (Doersch et al., 2023).

Given a track estimate (from the flow stage and TAP-Net's global match), every iteration

1. samples each frame's features in a ``(2 r + 1)^2``-cell window around the current
   estimate and correlates it with the query's feature (one value per cell) and with the
   query's own window in its query frame, cell by cell (what anchors the appearance, so
   drift is pulled back toward the point that was clicked);
2. mixes these, the current occlusion and uncertainty logits, the estimate's motion from
   the frame before and ``context`` (what the initialisation knows about each frame, such
   as the flow's forward-backward error and how far the query frame is) over time: a linear
   embedding, then residual blocks of a depthwise temporal 1-D convolution and a pointwise
   MLP;
3. predicts a position update (cells, times the stride), an occlusion logit update and an
   uncertainty logit update (positive: the estimate is more than ``uncertain_px`` off).

The same network runs every iteration, on estimates detached from the previous one (as
RAFT). Its last layer starts at zero, so before training the refiner returns its input
exactly; the first gradient then reaches only that layer, and every later one the whole
network. ``refiner_loss`` is TAP-Net's loss on every iteration plus the uncertainty's
cross-entropy. :func:`save_refiner` / :func:`load_refiner` write and read a weights file
(float16 by default, the shipped checkpoint) with its config.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from model.config import RefinerConfig
from model.losses import huber

Estimate = tuple[torch.Tensor, torch.Tensor, torch.Tensor]  # positions, occlusion, uncertainty


def sample_windows(
    features: torch.Tensor, positions: torch.Tensor, config: RefinerConfig
) -> torch.Tensor:
    """Features ``[B, T, C, h, w]`` sampled bilinearly (zero beyond the image) on a window
    of cells around ``positions`` ``[B, N, T, 2]`` (``(x, y)`` pixels of the
    ``resolution``-sized frame) -> ``[B, N, T, K, C]``, ``K = config.window`` in row-major
    order of the offsets (the centre is ``K // 2``)."""
    b, n, t = positions.shape[:3]
    r = config.radius
    steps = torch.arange(-r, r + 1, device=positions.device, dtype=positions.dtype)
    dy, dx = torch.meshgrid(steps, steps, indexing="ij")
    offsets = torch.stack([dx, dy], dim=-1).view(-1, 2) * config.stride  # [K, 2] px
    points = positions.transpose(1, 2)[:, :, :, None] + offsets  # [B, T, N, K, 2]
    grid = 2 * points / config.resolution - 1  # align_corners=False: pixel centres
    sampled = F.grid_sample(
        features.flatten(0, 1),  # [B * T, C, h, w]
        grid.flatten(0, 1),  # [B * T, N, K, 2]
        mode="bilinear",
        padding_mode="zeros",
        align_corners=False,
    )  # [B * T, C, N, K]
    return sampled.view(b, t, -1, n, config.window).permute(0, 3, 1, 4, 2)


def query_windows(
    features: torch.Tensor, queries: torch.Tensor, config: RefinerConfig
) -> torch.Tensor:
    """Each query's window in its own frame: features ``[B, T, C, h, w]``, queries
    ``[B, N, 3]`` as ``(t, x, y)`` (``t`` rounded, ``(x, y)`` px) -> ``[B, N, K, C]``."""
    b = queries.shape[0]
    frame = queries[..., 0].round().long()  # [B, N]
    own = features[torch.arange(b, device=features.device)[:, None], frame]  # [B, N, C, h, w]
    return sample_windows(own, queries[:, None, :, 1:], config)[:, 0]  # N frames of one point


class TemporalBlock(nn.Module):
    """``[M, T, width]`` -> same: ``x + dwconv(norm(x))``, then ``x + mlp(norm(x))``."""

    def __init__(self, width: int, kernel: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(width)
        self.temporal = nn.Conv1d(width, width, kernel, padding=kernel // 2, groups=width)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(
            nn.Linear(width, 2 * width), nn.GELU(), nn.Linear(2 * width, width)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.temporal(self.norm1(x).transpose(1, 2)).transpose(1, 2)
        return x + self.mlp(self.norm2(x))


class Refiner(nn.Module):
    """Iterative refinement of a track estimate against the query's appearance."""

    def __init__(self, config: RefinerConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or RefinerConfig()
        # Per frame: two correlation windows, the two logits, the motion from the frame
        # before, the context.
        self.embed = nn.Linear(2 * config.window + 4 + config.context, config.width)
        self.blocks = nn.ModuleList(
            TemporalBlock(config.width, config.temporal_kernel) for _ in range(config.blocks)
        )
        self.norm = nn.LayerNorm(config.width)
        self.out = nn.Linear(config.width, 4)  # d(x, y) in cells, d occlusion, d uncertainty
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def step(
        self,
        features: torch.Tensor,
        query_window: torch.Tensor,
        estimate: Estimate,
        context: torch.Tensor,
    ) -> Estimate:
        """One iteration: features ``[B, T, C, h, w]``, the query's window ``[B, N, K, C]``,
        an estimate (positions ``[B, N, T, 2]`` px, occlusion and uncertainty logits
        ``[B, N, T]``) and the context ``[B, N, T, config.context]`` -> the updated
        estimate."""
        positions, occlusion, uncertainty = estimate
        b, n, t = occlusion.shape
        window = sample_windows(features, positions, self.config)  # [B, N, T, K, C]
        centre = query_window[:, :, None, self.config.window // 2]  # [B, N, 1, C]
        to_query = torch.einsum("bntkc,bnuc->bntk", window, centre)  # [B, N, T, K]
        to_patch = (window * query_window[:, :, None]).sum(-1)  # [B, N, T, K]
        motion = torch.diff(positions, dim=2, prepend=positions[:, :, :1]) / self.config.stride
        x = torch.cat(
            [to_query, to_patch, occlusion[..., None], uncertainty[..., None], motion, context],
            dim=-1,
        )
        x = self.embed(x.flatten(0, 1))  # [B * N, T, width]
        for block in self.blocks:
            x = block(x)
        delta = self.out(self.norm(x)).view(b, n, t, 4)
        return (
            positions + delta[..., :2] * self.config.stride,
            occlusion + delta[..., 2],
            uncertainty + delta[..., 3],
        )

    def forward(
        self,
        features: torch.Tensor,
        query_window: torch.Tensor,
        estimate: Estimate,
        context: torch.Tensor,
    ) -> list[Estimate]:
        """``config.iterations`` refinements of ``estimate`` (see :meth:`step`), each from
        the previous one detached; returns every iteration's estimate, the last is final."""
        out = []
        for _ in range(self.config.iterations):
            detached = tuple(e.detach() for e in estimate)
            estimate = self.step(features, query_window, detached, context)
            out.append(estimate)
        return out


def refiner_loss(
    estimates: list[Estimate],
    gt_points: torch.Tensor,
    gt_occluded: torch.Tensor,
    config: RefinerConfig,
) -> torch.Tensor:
    """Mean over iterations of ``model.losses``' position Huber (visible frames, ``[-1, 1]``
    units) weighted ``position_weight``, the occlusion cross-entropy, and the cross-entropy
    of the uncertainty logit against "more than ``uncertain_px`` off" (visible frames).
    ``gt_points`` ``[B, N, T, 2]`` px, ``gt_occluded`` ``[B, N, T]`` bool."""
    half = config.resolution / 2
    visible = (~gt_occluded).float()
    count = visible.sum().clamp_min(1.0)
    total = gt_points.new_zeros(())
    for positions, occlusion, uncertainty in estimates:
        distance = torch.linalg.vector_norm(positions - gt_points, dim=-1)  # [B, N, T] px
        position = (huber(distance / half, config.huber_delta_px / half) * visible).sum()
        occluded = F.binary_cross_entropy_with_logits(occlusion, gt_occluded.float())
        off = (distance.detach() > config.uncertain_px).float()
        unsure = F.binary_cross_entropy_with_logits(uncertainty, off, reduction="none")
        total = total + config.position_weight * position / count + occluded
        total = total + (unsure * visible).sum() / count
    return total / len(estimates)


def save_refiner(
    refiner: Refiner, path: str | Path, meta: dict[str, Any] | None = None, half: bool = True
) -> None:
    """Write ``refiner``'s weights (float16 when ``half``) with its config and ``meta``."""
    state = {
        k: v.half() if half and v.is_floating_point() else v
        for k, v in refiner.state_dict().items()
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"config": refiner.config.to_dict(), "model": state, "meta": meta or {}}, path)


def load_refiner(path: str | Path) -> tuple[Refiner, dict[str, Any]]:
    """A float32 :class:`Refiner` in eval mode and the file's ``meta``, from a weights file
    (:func:`save_refiner`) or a training state file (``model.refiner_training``)."""
    saved = torch.load(path, map_location="cpu", weights_only=True)
    if "config" in saved:
        config, meta = saved["config"], saved.get("meta", {})
    else:
        config, meta = saved["train_config"]["refiner"], {"step": saved["step"]}
    refiner = Refiner(RefinerConfig(**config))
    refiner.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in saved["model"].items()}
    )
    return refiner.eval(), meta
