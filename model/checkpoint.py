"""Construction and checkpoint loading: the layer between the architecture and inference.

Two kinds of file, both ``torch.save`` dicts with a ``"config"`` (``TapNetConfig.to_dict``):

- a **weights** file (``save_weights``): ``"model"`` the state dict, float16 by default (the
  shipped checkpoint), plus free-form ``"meta"`` (step, validation metrics, ...);
- a **training state** file (``model.training``): weights in float32 with the optimiser and
  schedule, for resuming; :func:`load_model` reads its network too (to start another run
  from it, or to evaluate it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from model.config import TapNetConfig
from model.network import TapNet

DEFAULT_CHECKPOINT = Path(__file__).parent / "checkpoints" / "tapnet_small.pt"


def save_weights(
    model: TapNet, path: str | Path, meta: dict[str, Any] | None = None, half: bool = True
) -> None:
    """Write ``model``'s weights (float16 when ``half``) with its config and ``meta``."""
    state = {
        k: v.half() if half and v.is_floating_point() else v for k, v in model.state_dict().items()
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"config": model.config.to_dict(), "model": state, "meta": meta or {}}, path)


def load_model(
    path: str | Path, device: str | torch.device = "cpu"
) -> tuple[TapNet, dict[str, Any]]:
    """A :class:`TapNet` in eval mode, float32, on ``device``, and the file's ``meta``.

    ``path`` is a weights file, or a training state file (its network; ``meta`` its step)."""
    saved = torch.load(path, map_location="cpu", weights_only=True)
    if "config" in saved:
        config, meta = saved["config"], saved.get("meta", {})
    else:
        config, meta = saved["train_config"]["model"], {"step": saved["step"]}
    model = TapNet(TapNetConfig.from_dict(config))
    model.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in saved["model"].items()}
    )
    return model.to(device).eval(), meta
