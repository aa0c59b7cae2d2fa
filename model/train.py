"""``python -m model.train`` (also ``tapvid-annotator train``): the command line over
:func:`model.training.train` (TAP-Net), and ``python -m model.train refiner ...`` over
:func:`model.refiner_training.train_refiner` (the two-stage tracker's refiner)."""

from __future__ import annotations

import argparse
import sys

import torch

from model.config import TapNetConfig
from model.refiner_training import RefinerTrainConfig, train_refiner
from model.training import TrainConfig, train


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Parse arguments and train (resuming from ``OUT/last.pt`` when it exists); 0 when done."""
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["refiner"]:
        return refiner_main(argv[1:], f"{prog or 'python -m model.train'} refiner")
    defaults, model_defaults = TrainConfig(), TapNetConfig()
    p = argparse.ArgumentParser(prog=prog, description=__doc__)
    p.add_argument("--out", default="runs/tapnet", help="checkpoint folder")
    p.add_argument("--width", type=float, default=1.0, help="backbone width multiplier")
    p.add_argument(
        "--resolution", type=int, default=model_defaults.resolution, help="square frame side"
    )
    p.add_argument("--frames", type=int, default=defaults.n_frames, help="frames per clip")
    p.add_argument("--steps", type=int, default=defaults.steps)
    p.add_argument("--batch-size", type=int, default=defaults.batch_size)
    p.add_argument("--n-queries", type=int, default=defaults.n_queries)
    p.add_argument("--lr", type=float, default=defaults.learning_rate)
    p.add_argument("--warmup", type=int, default=defaults.warmup_steps)
    p.add_argument("--scene-reuse", type=int, default=defaults.scene_reuse)
    p.add_argument(
        "--head-init-sharpness",
        type=float,
        default=defaults.head_init_sharpness,
        help="start the position head as softmax(sharpness * cost); 0: default init",
    )
    p.add_argument(
        "--init-weights",
        default=None,
        help="start from this weights or state file (e.g. a lower-resolution run's last.pt)",
    )
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--validate-every", type=int, default=defaults.validate_every)
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.add_argument("--device", default=None, help="cuda or cpu (default: cuda if present)")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    config = TrainConfig(
        model=TapNetConfig(resolution=args.resolution, width=args.width),
        steps=args.steps,
        n_frames=args.frames,
        batch_size=args.batch_size,
        n_queries=args.n_queries,
        learning_rate=args.lr,
        warmup_steps=args.warmup,
        head_init_sharpness=args.head_init_sharpness,
        init_weights=args.init_weights,
        seed=args.seed,
        validate_every=args.validate_every,
        checkpoint_every=args.validate_every,
    )
    print(f"best checkpoint: {train(config, args.out, args.device)}")
    return 0


def refiner_main(argv: list[str], prog: str | None = None) -> int:
    """``refiner``: train the two-stage tracker's refiner on cached clips; 0 when done."""
    d = RefinerTrainConfig()
    p = argparse.ArgumentParser(prog=prog, description=refiner_main.__doc__)
    p.add_argument("--out", default="runs/refiner", help="checkpoint folder")
    p.add_argument("--cache", default="runs/refiner-clips", help="clip cache folder")
    p.add_argument("--tapnet", default=None, help="TAP-Net weights (default: shipped)")
    p.add_argument("--steps", type=int, default=d.steps)
    p.add_argument("--clips", type=int, default=d.n_clips, help="distinct training clips")
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--frames", type=int, default=d.n_frames, help="frames per clip")
    p.add_argument("--n-queries", type=int, default=d.n_queries)
    p.add_argument("--gentle-every", type=int, default=d.gentle_every)
    p.add_argument("--lr", type=float, default=d.learning_rate)
    p.add_argument("--warmup", type=int, default=d.warmup_steps)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--validate-every", type=int, default=d.validate_every)
    p.add_argument("--minutes", type=float, default=None, help="stop (resumable) after this")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.add_argument("--device", default=None, help="cuda or cpu (default: cuda if present)")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    config = RefinerTrainConfig(
        tapnet_checkpoint=args.tapnet,
        steps=args.steps,
        n_clips=args.clips,
        batch_size=args.batch_size,
        n_frames=args.frames,
        n_queries=args.n_queries,
        gentle_every=args.gentle_every,
        learning_rate=args.lr,
        warmup_steps=args.warmup,
        seed=args.seed,
        validate_every=args.validate_every,
    )
    best = train_refiner(config, args.out, args.cache, args.device, minutes=args.minutes)
    print(f"best checkpoint: {best}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
