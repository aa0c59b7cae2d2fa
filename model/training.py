"""Training TAP-Net on on-the-fly synthetic video (``python -m model.train``).

**Data.** Every clip is a fresh ``scenes.gentle.make_video`` scene of ``n_frames`` frames
at 256x256 with exact ground truth. Seeds are split so no training clip is ever an
evaluation clip: training clip ``i`` of step ``s`` with run seed ``r`` uses video seed
``TRAIN_SEED_BASE + r * 10**8 + (s * batch_size + i) // scene_reuse`` (all ``>= 10**9``;
``scene_reuse`` consecutive clips share a scene, each with its own crop, jitter and
queries); the validation clips picked for the best checkpoint use ``VALIDATION_SEED_BASE + i`` and
``benchmarks/tapnet_eval.py`` uses ``EVAL_SEED_BASE + i`` (both far below ``10**9``).

**Augmentation.** A random square crop of 75-100% of the side, resized back to 256x256
(points outside the crop become occluded), and a per-clip colour jitter (brightness,
contrast, saturation, per-channel gain). Queries are ground-truth points visible in the
crop at a uniformly random query frame.

**Initialisation.** PyTorch's defaults, except that the position head starts by picking
the cost volume's peak (``head_init_sharpness``; not in the paper, which trains for 50,000
steps on 64 TPU cores): the first predictions are then the best match of random features,
and a short CPU run spends its steps on the features, not on finding the peak.

``init_weights`` starts a run from another run's weights instead (the CPU recipe trains at
128x128, then goes on at 256x256: see ``model/README.md``).

**Optimisation** (paper appendix): AdamW, betas (0.9, 0.95), weight decay 1e-2, linear
warm-up then cosine decay to 0; gradient norm clipped.

**Determinism.** Model initialisation comes from ``seed`` and every clip from its own seed
and step, so a run (and a resumed run) is reproducible on the same device and thread count.

**Checkpoints.** ``<dir>/last.pt`` (float32 weights, optimiser, schedule, step) every
``checkpoint_every`` steps and at the end; resuming picks it up. ``<dir>/best.pt`` (float16
weights) whenever the validation average Jaccard improves.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from model.checkpoint import load_model, resume_training_state, save_training_state, save_weights
from model.config import TapNetConfig
from model.losses import tapnet_loss
from model.network import TapNet
from model.tapvid import compute_tapvid_metrics
from scenes.gentle import make_video

TRAIN_SEED_BASE = 10**9
VALIDATION_SEED_BASE = 900_000
EVAL_SEED_BASE = 800_000


@dataclass(frozen=True)
class TrainConfig:
    """Training run settings (the model's own are in ``model``)."""

    model: TapNetConfig = TapNetConfig()
    steps: int = 50_000
    batch_size: int = 4
    n_frames: int = 24
    n_queries: int = 64
    learning_rate: float = 2e-3
    warmup_steps: int = 5_000
    weight_decay: float = 1e-2
    betas: tuple[float, float] = (0.9, 0.95)
    grad_clip: float = 1.0
    # The position head starts as softmax(sharpness * cost) (TrackHeads.pick_cost_peak), so
    # the first predictions are the best feature match; 0 keeps PyTorch's default init.
    head_init_sharpness: float = 60.0
    # A weights or training state file (model.checkpoint) to start from instead, e.g. a
    # run at a lower resolution: the architecture must be the same apart from ``resolution``.
    init_weights: str | None = None
    scene_reuse: int = 1  # consecutive clips cut from one rendered scene (rendering is slow)
    min_crop: float = 0.75  # smallest crop side, as a fraction of the frame side
    seed: int = 0
    checkpoint_every: int = 100
    validate_every: int = 100
    n_validation: int = 4


@dataclass(frozen=True, eq=False)
class Clip:
    """One training example at the model resolution.

    ``frames`` ``[T, 3, S, S]`` float32 in [-1, 1]; ``queries`` ``[N, 3]`` as ``(t, x, y)``;
    ``points`` ``[N, T, 2]`` as ``(x, y)`` pixels; ``occluded`` ``[N, T]`` bool.
    """

    frames: np.ndarray
    queries: np.ndarray
    points: np.ndarray
    occluded: np.ndarray


def _colour_jitter(frames: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``[T, H, W, 3]`` float in 0..255 -> same, jittered once for the whole clip."""
    grey = frames.mean(axis=-1, keepdims=True)
    frames = grey + (frames - grey) * rng.uniform(0.6, 1.4)  # saturation
    mean = frames.mean()
    frames = mean + (frames - mean) * rng.uniform(0.7, 1.3)  # contrast
    frames = frames * rng.uniform(0.9, 1.1, size=3) + rng.uniform(-25, 25)  # gain, brightness
    return np.clip(frames, 0, 255)


@dataclass(frozen=True, eq=False)
class Scene:
    """A rendered synthetic video: ``frames`` ``[T, S, S, 3]`` uint8 and ground truth for
    ``4 * n_queries`` random visible points (``queries`` ``[M, 3]`` as ``(t, x, y)``,
    ``points`` ``[M, T, 2]`` as ``(x, y)``, ``occluded`` ``[M, T]``)."""

    frames: np.ndarray
    queries: np.ndarray
    points: np.ndarray
    occluded: np.ndarray


def render_scene(seed: int, config: TrainConfig) -> Scene:
    """The synthetic video of seed ``seed`` and a pool of its ground-truth tracks."""
    size = config.model.resolution
    video = make_video(seed, config.n_frames, size, size)
    tracks = video.sample_tracks(4 * config.n_queries, np.random.default_rng(seed))
    return Scene(video.frames, tracks.queries, tracks.points, tracks.occluded)


def make_clip(scene: Scene, config: TrainConfig, augment: bool, rng: np.random.Generator) -> Clip:
    """A training example from ``scene``: cropped and jittered when ``augment``, with
    ``n_queries`` of its points (visible in the crop at their query frame)."""
    size = config.model.resolution
    frames = scene.frames.astype(np.float32)  # [T, S, S, 3]
    points, occluded, queries = scene.points.copy(), scene.occluded.copy(), scene.queries
    if augment:
        side = rng.uniform(config.min_crop, 1.0) * size
        x0, y0 = rng.uniform(0, size - side, size=2)
        scale = size / side
        affine = np.array([[scale, 0, -x0 * scale], [0, scale, -y0 * scale]])
        # cv2 pixel centres are integers: conjugate by the half-pixel shift (DESIGN.md).
        shift = affine[:, 2] + 0.5 * (affine[:, :2].sum(axis=1) - 1)
        cv_affine = np.concatenate([affine[:, :2], shift[:, None]], axis=1)
        frames = np.stack(
            [cv2.warpAffine(f, cv_affine, (size, size), flags=cv2.INTER_LINEAR) for f in frames]
        )
        frames = _colour_jitter(frames, rng)
        points = (points - [x0, y0]) * scale
        queries = np.concatenate([queries[:, :1], (queries[:, 1:] - [x0, y0]) * scale], axis=1)
        outside = np.any((points < 0) | (points >= size), axis=-1)
        occluded |= outside
        inside = np.all((queries[:, 1:] >= 0) & (queries[:, 1:] < size), axis=1)
    else:
        inside = np.ones(len(queries), bool)
    pool = np.flatnonzero(inside)
    pick = rng.choice(pool, config.n_queries, replace=len(pool) < config.n_queries)
    return Clip(
        frames=np.ascontiguousarray((frames.transpose(0, 3, 1, 2) / 127.5 - 1), np.float32),
        queries=queries[pick].astype(np.float32),
        points=points[pick].astype(np.float32),
        occluded=occluded[pick],
    )


def collate(clips: list[Clip], device: torch.device) -> tuple[torch.Tensor, ...]:
    """Clips -> ``video [B, T, 3, S, S]``, ``queries [B, N, 3]``, ``points [B, N, T, 2]``,
    ``occluded [B, N, T]`` tensors on ``device``."""
    return tuple(
        torch.from_numpy(np.stack([getattr(c, k) for c in clips])).to(device)
        for k in ("frames", "queries", "points", "occluded")
    )


def learning_rate(step: int, config: TrainConfig) -> float:
    """Linear warm-up to ``learning_rate`` over ``warmup_steps``, cosine decay to 0 at
    ``steps``."""
    if step < config.warmup_steps:
        return config.learning_rate * (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, config.steps - config.warmup_steps)
    return config.learning_rate * 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))


@torch.no_grad()
def validate(model: TapNet, clips: list[Clip], device: torch.device) -> dict[str, float]:
    """Mean loss and TAP-Vid metrics (strided mode) over the validation clips."""
    model.eval()
    losses, jaccard, within, occ_acc = [], [], [], []
    for clip in clips:
        video, queries, points, occluded = collate([clip], device)
        positions, logits = model(video, queries)
        losses.append(float(tapnet_loss(positions, logits, points, occluded, model.config)[0]))
        tyx = clip.queries[None][..., [0, 2, 1]]
        metrics = compute_tapvid_metrics(
            tyx,
            clip.occluded[None],
            clip.points[None],
            (logits > 0).cpu().numpy(),
            positions.cpu().numpy(),
            "strided",
        )
        jaccard.append(metrics["average_jaccard"][0])
        within.append(metrics["average_pts_within_thresh"][0])
        occ_acc.append(metrics["occlusion_accuracy"][0])
    model.train()
    return {
        "loss": float(np.mean(losses)),
        "average_jaccard": float(np.nanmean(jaccard)),
        "average_pts_within_thresh": float(np.nanmean(within)),
        "occlusion_accuracy": float(np.nanmean(occ_acc)),
    }


def start_from(model: TapNet, weights: str | Path) -> None:
    """Load a weights or training state file into ``model``; its architecture must match
    but for resolution (the network is fully convolutional, so a low-resolution run can seed
    a full one)."""
    seed, _ = load_model(weights)
    if replace(seed.config, resolution=model.config.resolution) != model.config:
        raise ValueError(
            f"{weights}: its architecture ({seed.config}) differs from this run's "
            f"({model.config}) in more than the resolution"
        )
    model.load_state_dict(seed.state_dict())


def initial_model(config: TrainConfig) -> TapNet:
    """The network a fresh run starts from: seeded by ``config.seed``, then
    ``init_weights`` loaded, or the position head set to pick the cost peak."""
    torch.manual_seed(config.seed)
    model = TapNet(config.model)
    if config.init_weights:
        start_from(model, config.init_weights)
    elif config.head_init_sharpness:
        model.heads.pick_cost_peak(config.head_init_sharpness)
    return model


def train(
    config: TrainConfig,
    out_dir: str | Path,
    device: str | None = None,
    stop_at: int | None = None,
) -> Path:
    """Train (or resume) into ``out_dir``; returns the path of the best checkpoint.

    ``stop_at`` ends this call after that step (state saved, resumable), for time-boxed runs.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    model = initial_model(config).to(dev)
    optimiser = torch.optim.AdamW(
        model.parameters(),
        lr=config.learning_rate,
        betas=config.betas,
        weight_decay=config.weight_decay,
    )
    last_path, best_path = out_dir / "last.pt", out_dir / "best.pt"
    step, best = resume_training_state(last_path, model, optimiser, dev)
    validation = [
        make_clip(
            render_scene(VALIDATION_SEED_BASE + i, config), config, False, np.random.default_rng(i)
        )
        for i in range(config.n_validation)
    ]
    scenes: dict[int, Scene] = {}  # video seed -> scene, for the steps that reuse it

    def save_state() -> None:
        save_training_state(
            last_path, model, optimiser, step=step, best=best, train_config=asdict(config)
        )

    model.train()
    bar = tqdm(total=config.steps, initial=step, desc="train", unit="step")
    started, clips_done = time.perf_counter(), 0
    end = config.steps if stop_at is None else min(stop_at, config.steps)
    while step < end:
        clips = []
        for i in range(config.batch_size):
            index = step * config.batch_size + i
            seed = TRAIN_SEED_BASE + config.seed * 10**8 + index // config.scene_reuse
            if seed not in scenes:
                scenes = {k: v for k, v in scenes.items() if k >= seed - config.batch_size}
                scenes[seed] = render_scene(seed, config)
            rng = np.random.default_rng([config.seed, index])
            clips.append(make_clip(scenes[seed], config, True, rng))
        video, queries, points, occluded = collate(clips, dev)
        for group in optimiser.param_groups:
            group["lr"] = learning_rate(step, config)
        positions, logits = model(video, queries)
        loss, parts = tapnet_loss(positions, logits, points, occluded, config.model)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
        optimiser.step()
        step += 1
        clips_done += config.batch_size
        rate = clips_done / (time.perf_counter() - started)
        bar.set_postfix(
            loss=f"{float(loss.detach()):.3f}",
            pos=f"{parts['position']:.4f}",
            occ=f"{parts['occlusion']:.3f}",
            clips_s=f"{rate:.2f}",
        )
        bar.update()
        if step % config.validate_every == 0 or step == config.steps:
            metrics = validate(model, validation, dev)
            bar.write(f"step {step}: " + ", ".join(f"{k} {v:.4f}" for k, v in metrics.items()))
            if metrics["average_jaccard"] > best:
                best = metrics["average_jaccard"]
                save_weights(
                    model,
                    best_path,
                    {"step": step, "validation": metrics, "train_config": asdict(config)},
                )
        if step % config.checkpoint_every == 0 or step == end:
            save_state()
    bar.close()
    return best_path
