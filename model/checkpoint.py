"""Construction and checkpoint loading: the layer between the architecture and inference.

Two kinds of file, both ``torch.save`` dicts with a ``"config"`` (``TapNetConfig.to_dict``):

- a **weights** file (``save_weights``): ``"model"`` the state dict, float16 by default (the
  shipped checkpoint), plus free-form ``"meta"`` (step, validation metrics, ...);
- a **training state** file (``last.pt`` of a run of ``model.training`` or
  ``model.refiner_training``): weights in float32 with the optimiser, the step, the best
  validation score and the run's config, for resuming (:func:`save_training_state`,
  :func:`resume_training_state`); :func:`load_model` reads a TAP-Net run's network too (to
  start another run from it, or to evaluate it).
"""

from __future__ import annotations

import math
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


def save_training_state(
    path: Path,
    model: torch.nn.Module,
    optimiser: torch.optim.Optimizer,
    *,
    step: int,
    best: float,
    train_config: dict[str, Any],
) -> None:
    """Write a run's training state to ``path`` through a temporary file renamed over it, so
    that an interruption while saving leaves the previous state whole."""
    state = {
        "model": model.state_dict(),
        "optimiser": optimiser.state_dict(),
        "step": step,
        "best": best,
        "train_config": train_config,
    }
    partial = path.with_suffix(".tmp")
    torch.save(state, partial)
    partial.rename(path)


def resume_training_state(
    path: Path, model: torch.nn.Module, optimiser: torch.optim.Optimizer, device: torch.device
) -> tuple[int, float]:
    """Load the state at ``path`` into ``model`` and ``optimiser`` and return its ``(step,
    best)``; ``(0, -inf)`` and nothing loaded when there is no state yet."""
    if not path.exists():
        return 0, -math.inf
    state = torch.load(path, map_location=device, weights_only=False)
    model.load_state_dict(state["model"])
    optimiser.load_state_dict(state["optimiser"])
    return state["step"], state["best"]
