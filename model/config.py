"""Model configuration: frozen dataclasses, the only home of the model's numbers.

:class:`TapNetConfig` is TAP-Net; its defaults are the published model (paper, "TAP-Net" and
its implementation appendix): a TSM-ResNet-18 at 256x256 with output stride 8 and
256-channel features, temporal shift in the first two residual units, a soft argmax within
5 grid cells, a Huber threshold of 4 px at 256x256. ``width`` scales every backbone channel
count (the 256-channel output too) so a model small enough to train on a CPU exists;
``width=1.0`` is the published size. :class:`RefinerConfig` is the refiner of two-stage
tracking (``model.refiner``), whose ``width`` is the same kind of knob.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class TapNetConfig:
    """Architecture and loss hyper-parameters of TAP-Net.

    Image coordinates follow DESIGN.md: ``(x, y)`` pixels, origin at the outer top-left
    corner of the ``resolution x resolution`` input.
    """

    resolution: int = 256  # the model sees square frames of this size
    width: float = 1.0  # multiplier on every backbone channel count; 1.0 is published
    stem_channels: int = 64  # 7x7 stride-2 conv, then 3x3 stride-2 max pool (stride 4)
    # Four ResNet-18 "layers" of two residual units each; stride and dilation per layer.
    layer_channels: tuple[int, int, int, int] = (64, 128, 256, 256)
    layer_strides: tuple[int, int, int, int] = (1, 2, 1, 1)
    layer_dilations: tuple[int, int, int, int] = (1, 1, 2, 4)
    shift_units: int = 2  # the first this many residual units shift in time
    shift_fraction: float = 1 / 8  # of the channels, in each temporal direction
    head_channels: int = 16  # per-frame 3x3 conv on the cost volume
    occlusion_conv_channels: int = 32  # stride-2 3x3 conv of the occlusion branch
    occlusion_hidden: int = 16  # hidden linear layer of the occlusion branch
    soft_argmax_radius: float = 5.0  # grid cells around the argmax that are averaged
    huber_delta_px: float = 4.0  # Huber threshold, pixels at ``resolution`` (1/32 in [-1, 1])
    position_weight: float = 100.0  # weight of the Huber term (see model.losses)
    occlusion_weight: float = 1.0  # weight of the occlusion cross-entropy

    @property
    def stride(self) -> int:
        """Output stride of the feature grid (8 for the published model)."""
        s = 4
        for layer_stride in self.layer_strides:
            s *= layer_stride
        return s

    def channels(self, n: int) -> int:
        """``n`` published channels scaled by ``width`` (at least 8, a multiple of 8, so
        1/8 of them is a whole number for the temporal shift)."""
        return max(8, int(round(n * self.width / 8)) * 8)

    @property
    def feature_channels(self) -> int:
        """Channels of the L2-normalised feature grid (256 for the published model)."""
        return self.channels(self.layer_channels[-1])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form for checkpoints."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TapNetConfig:
        """Inverse of :meth:`to_dict` (lists from JSON become tuples)."""
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


@dataclass(frozen=True)
class RefinerConfig:
    """Hyper-parameters of the TAPIR-style refiner (``model.refiner``, Doersch et al.,
    ICCV 2023). Positions are pixels of the features' ``resolution x resolution`` frames,
    windows are measured in feature cells (``stride`` px each)."""

    feature_channels: int = 128  # of the features it reads (the shipped TAP-Net's width 0.5)
    stride: int = 8  # pixels per feature cell at the model's resolution
    radius: int = 3  # a window of (2 radius + 1)^2 cells around the estimate and the query
    width: int = 64  # channels of the temporal mixer; the knob for a CPU-sized model
    blocks: int = 2  # residual blocks of depthwise temporal conv + pointwise MLP
    temporal_kernel: int = 3  # frames each depthwise 1-D conv mixes (odd, centred)
    iterations: int = 4  # refinement steps, one shared network (TAPIR uses 4)
    position_weight: float = 100.0  # on the Huber term, as TapNetConfig (model.losses)
    huber_delta_px: float = 4.0  # Huber threshold at ``resolution``, as TapNetConfig
    resolution: int = 256  # frame side of the positions (for the loss's [-1, 1] scaling)
    uncertain_px: float = 6.0  # off by more: the uncertainty target (TAPIR's threshold)
    context: int = 3  # per-frame inputs from the initialisation (model.two_stage.CONTEXT)

    @property
    def window(self) -> int:
        """Cells in a correlation window: ``(2 radius + 1)^2``."""
        return (2 * self.radius + 1) ** 2

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form for checkpoints."""
        return asdict(self)
