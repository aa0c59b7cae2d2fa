"""``tapvid-annotator train``: the same arguments as ``python -m model.train``, a real run."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from model.checkpoint import load_model
from server.cli.main import main


def test_train_runs_a_few_steps_on_tiny_videos(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "run"
    tiny = ["--resolution", "64", "--width", "0.125", "--frames", "5", "--batch-size", "1"]
    schedule = ["--n-queries", "4", "--warmup", "1", "--validate-every", "2", "--threads", "1"]
    assert main(["train", "--out", str(out), "--steps", "2", *tiny, *schedule]) == 0
    assert f"best checkpoint: {out / 'best.pt'}" in capsys.readouterr().out
    state = torch.load(out / "last.pt", weights_only=False)
    assert state["step"] == 2 and state["train_config"]["n_frames"] == 5
    model, meta = load_model(out / "best.pt")
    assert model.config.resolution == 64 and model.config.width == 0.125
    assert meta["step"] == 2
    # Run again with more steps: it resumes from last.pt instead of starting over.
    assert main(["train", "--out", str(out), "--steps", "3", *tiny, *schedule]) == 0
    assert torch.load(out / "last.pt", weights_only=False)["step"] == 3


def test_train_help_lists_the_training_arguments(capsys) -> None:  # noqa: ANN001
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: tapvid-annotator train") and "--steps" in text
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "train TAP-Net on synthetic video" in capsys.readouterr().out
