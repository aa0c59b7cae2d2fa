"""TSM-ResNet-18 backbone: per-frame features with a short temporal receptive field.

A pre-activation ResNet-18 (He et al., "Identity Mappings in Deep Residual Networks"): a
7x7 stride-2 stem and a 3x3 stride-2 max pool, then four layers of two residual units, each
unit two 3x3 convolutions preceded by BatchNorm + ReLU. The first ``shift_units`` units
shift 1/8 of the channels one frame forward in time and 1/8 one frame backward (TSM, Lin et
al.) at the start of their residual branch, zero-padded at the clip ends; there is no
temporal downsampling. The later layers use dilation instead of stride so the output stride
is 8 (a 32x32 grid at 256x256). A final BatchNorm + ReLU, a 1x1 projection to
``feature_channels`` and an L2 normalisation over channels give the feature grid.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from model.config import TapNetConfig


def temporal_shift(x: torch.Tensor, n_frames: int, fraction: float) -> torch.Tensor:
    """Shift channels in time, TSM style.

    ``x`` is ``[B * T, C, H, W]`` (frames of one clip contiguous). With ``k = C * fraction``
    channels per direction: output channels ``[0, k)`` at frame ``t`` hold input frame
    ``t - 1`` (moved forward in time), channels ``[k, 2k)`` hold frame ``t + 1`` (moved
    backward), the rest are unchanged; frames shifted in from outside the clip are zero.
    """
    bt, c, h, w = x.shape
    k = int(c * fraction)
    x = x.view(bt // n_frames, n_frames, c, h, w)  # [B, T, C, H, W]
    out = torch.zeros_like(x)
    out[:, 1:, :k] = x[:, :-1, :k]
    out[:, :-1, k : 2 * k] = x[:, 1:, k : 2 * k]
    out[:, :, 2 * k :] = x[:, :, 2 * k :]
    return out.view(bt, c, h, w)


class PreActUnit(nn.Module):
    """Pre-activation residual unit: ``x + conv(relu(bn(conv(shift(relu(bn(x)))))))``.

    Maps ``[B * T, C_in, H, W]`` to ``[B * T, C_out, H / stride, W / stride]``.
    """

    def __init__(
        self,
        c_in: int,
        c_out: int,
        stride: int,
        dilation: int,
        shift_fraction: float | None,
    ) -> None:
        super().__init__()
        self.shift_fraction = shift_fraction  # None: no temporal shift in this unit
        self.bn1 = nn.BatchNorm2d(c_in)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, dilation, dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, dilation, dilation, bias=False)
        self.projection = (
            nn.Conv2d(c_in, c_out, 1, stride, bias=False) if stride != 1 or c_in != c_out else None
        )

    def forward(self, x: torch.Tensor, n_frames: int) -> torch.Tensor:
        """``x`` ``[B * T, C_in, H, W]``, ``n_frames`` = T -> ``[B * T, C_out, H', W']``."""
        pre = F.relu(self.bn1(x))
        shortcut = x if self.projection is None else self.projection(pre)
        if self.shift_fraction is not None:
            pre = temporal_shift(pre, n_frames, self.shift_fraction)
        out = self.conv1(pre)
        out = self.conv2(F.relu(self.bn2(out)))
        return shortcut + out


class TSMResNet18(nn.Module):
    """Video ``[B, T, 3, H, W]`` in [-1, 1] -> features ``[B, T, D, H / 8, W / 8]``, unit L2
    norm over ``D = config.feature_channels``."""

    def __init__(self, config: TapNetConfig) -> None:
        super().__init__()
        c = config.channels
        self.stem = nn.Conv2d(3, c(config.stem_channels), 7, 2, 3, bias=False)
        units = []
        c_in = c(config.stem_channels)
        for layer, n in enumerate(config.layer_channels):
            for i in range(2):
                shift = config.shift_fraction if len(units) < config.shift_units else None
                stride = config.layer_strides[layer] if i == 0 else 1
                units.append(PreActUnit(c_in, c(n), stride, config.layer_dilations[layer], shift))
                c_in = c(n)
        self.units = nn.ModuleList(units)
        self.final_bn = nn.BatchNorm2d(c_in)
        self.head = nn.Conv2d(c_in, config.feature_channels, 1)

    def forward(self, video: torch.Tensor) -> torch.Tensor:
        """``video`` ``[B, T, 3, H, W]`` -> ``[B, T, D, H / 8, W / 8]`` L2-normalised."""
        b, t = video.shape[:2]
        x = video.flatten(0, 1)  # [B * T, 3, H, W]
        x = F.max_pool2d(self.stem(x), 3, 2, 1)  # [B * T, C, H / 4, W / 4]
        for unit in self.units:
            x = unit(x, t)
        x = self.head(F.relu(self.final_bn(x)))  # [B * T, D, H / 8, W / 8]
        x = F.normalize(x, dim=1)
        return x.view(b, t, *x.shape[1:])
