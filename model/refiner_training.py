"""Training the two-stage tracker's refiner (issue 13 item 4; ``python -m model.train refiner``).

TAP-Net stays frozen (the shipped checkpoint, or ``tapnet_checkpoint``): it is the feature
extractor and the global match, and only the refiner (``model.refiner``) learns.

**Data.** Clip ``i`` of run seed ``r`` is the scene of seed ``TRAIN_SEED_BASE + r * 10**8 +
i`` (``scenes.hard``'s training seeds, all ``>= 10**9``): every ``gentle_every``-th a gentle
scene (``scenes.gentle.make_video``), the others hard ones (``scenes.hard.make_video``)
through an H.264 round trip, as an uploaded video is; ``n_frames`` frames at the model's
resolution. Each clip is made once and cached (``ClipCache``): TAP-Net's features (float16),
a pool of ground-truth tracks with a query on each (half the track's first visible frame,
TAP-Vid's ``first``, half a random visible one), and the tracker's first two stages for those
queries on the clip's DIS flow (``TwoStagePredictor.initialise``).
Validation clips come from ``scenes.hard.VALIDATION_SEEDS`` the same way.

**A step** takes ``batch_size`` clips (each epoch of ``n_clips`` a permutation of them, from
the seed) and ``n_queries`` of each clip's pool, and refines from their cached start; the
loss is ``model.refiner.refiner_loss``. AdamW,
linear warm-up then cosine decay (``model.training.learning_rate``), gradient norm clipped.

**Determinism.** The refiner's initialisation comes from ``seed``, every clip from its own
seed and every step's queries from ``(seed, step)``, so a run, resumed or not, is
reproducible on the same device and thread count.

**Checkpoints.** ``<out>/last.pt`` (float32 weights, optimiser, step) every
``checkpoint_minutes`` and at the end; training resumes from it. ``<out>/best.pt``
(``model.refiner.save_refiner``, float16) whenever the validation average Jaccard (``first``
queries) improves; its ``meta`` holds the initialisation's own figure for comparison.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from model.checkpoint import DEFAULT_CHECKPOINT, resume_training_state, save_training_state
from model.config import RefinerConfig
from model.refiner import Refiner, refiner_loss, save_refiner
from model.tapnet import TapNetPredictor
from model.tapvid import compute_tapvid_metrics
from model.training import learning_rate
from model.two_stage import Start, TwoStagePredictor
from opticalflow.engines import get_engine
from opticalflow.fields import ArrayFlow
from scenes.gentle import make_video as make_gentle
from scenes.hard import TRAIN_SEED_BASE, VALIDATION_SEEDS
from scenes.hard import make_video as make_hard


@dataclass(frozen=True)
class RefinerTrainConfig:
    """Refiner training run settings (the refiner's own are in ``refiner``; ``None``: the
    default refiner for the TAP-Net's features)."""

    refiner: RefinerConfig | None = None
    tapnet_checkpoint: str | None = None  # default the shipped one
    steps: int = 3000
    n_clips: int = 256  # distinct training clips, cycled through
    batch_size: int = 2
    n_frames: int = 24
    n_queries: int = 32  # per clip and step
    pool: int = 128  # ground-truth tracks (with their queries) kept per clip
    gentle_every: int = 4  # every this many clips a gentle scene (0: none)
    codec: str | None = "h264"  # round trip of the hard clips
    learning_rate: float = 1e-3
    warmup_steps: int = 100
    weight_decay: float = 1e-2
    betas: tuple[float, float] = (0.9, 0.95)
    grad_clip: float = 1.0
    seed: int = 0
    checkpoint_minutes: float = 10.0
    validate_every: int = 250
    n_validation: int = 6


@dataclass(frozen=True, eq=False)
class CachedClip:
    """A clip as cached: TAP-Net's ``features`` ``[1, T, D, h, w]`` float32, a pool of
    ``M`` ground-truth tracks (``queries`` ``[M, 3]`` ``(t, x, y)``, ``points`` ``[M, T,
    2]`` px, ``occluded`` ``[M, T]``) and the tracker's :class:`Start` for those queries."""

    features: torch.Tensor
    queries: np.ndarray
    points: np.ndarray
    occluded: np.ndarray
    start: Start


class ClipCache:
    """Clips made on first use and kept on disk (``<folder>/clip-<set>-<seed>.pt``).

    Making one renders the scene, computes the DIS flow both ways, TAP-Net's features, and
    the tracker's first two stages for the pool's queries (``TwoStagePredictor.initialise``):
    the flow is read only there, so the cache keeps the initialisation it gives, not the
    flow (what a step needs, in a tenth of the space)."""

    def __init__(
        self, folder: str | Path, tracker: TwoStagePredictor, config: RefinerTrainConfig
    ) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.tracker = tracker
        self.config = config
        self.engine = get_engine("dis")

    def get(self, seed: int, gentle: bool, first: float = 0.5) -> CachedClip:
        """The clip of ``seed`` (a gentle or a hard scene), made and cached if new; each
        pool track is queried at its first visible frame with probability ``first``, else
        at a random visible one."""
        name = f"clip-{'gentle' if gentle else 'hard'}-{seed}-{self.config.n_frames}.pt"
        path = self.folder / name
        if not path.exists():
            torch.save(self._make(seed, gentle, first), path.with_suffix(".tmp"))
            path.with_suffix(".tmp").rename(path)
        saved = torch.load(path, weights_only=False)
        device = self.tracker.tapnet.device
        estimate, *rest = saved["start"]
        start = Start(tuple(e.to(device) for e in estimate), *(t.to(device) for t in rest))
        return CachedClip(
            saved["features"].to(device).float(),
            saved["queries"],
            saved["points"],
            saved["occluded"],
            start,
        )

    def _make(self, seed: int, gentle: bool, first: float) -> dict[str, Any]:
        size, n = self.tracker.tapnet.size, self.config.n_frames
        if gentle:
            video = make_gentle(seed, n, size, size)
        else:
            video = make_hard(seed, n, size, size, codec=self.config.codec)
        frames = video.frames
        rng = np.random.default_rng(seed)
        tracks = video.sample_tracks(self.config.pool, rng)
        queries = pick_queries(tracks.occluded, tracks.points, rng, first)
        pairs = range(n - 1)
        forward = np.stack([self.engine.compute(frames[t], frames[t + 1]) for t in pairs])
        backward = np.stack([self.engine.compute(frames[t + 1], frames[t]) for t in pairs])
        features = self.tracker.features(frames)
        start = self.tracker.initialise(
            features, ArrayFlow(forward, backward), queries, (size, size)
        )
        return {
            "features": features.half().cpu(),
            "queries": queries,
            "points": tracks.points.astype(np.float32),
            "occluded": tracks.occluded,
            "start": [
                [e.cpu() for e in start.estimate],
                start.context.cpu(),
                start.windows.cpu(),
                start.matched.cpu(),
                start.seen.cpu(),
            ],
        }


def pick_queries(
    occluded: np.ndarray, points: np.ndarray, rng: np.random.Generator, first: float
) -> np.ndarray:
    """A query ``[M, 3]`` ``(t, x, y)`` on each track (``occluded`` ``[M, T]``, ``points``
    ``[M, T, 2]``): its first visible frame with probability ``first``, else a random
    visible one."""
    frames = np.empty(len(points), int)
    for i, hidden in enumerate(occluded):
        visible = np.flatnonzero(~hidden)
        frames[i] = visible[0] if rng.random() < first else rng.choice(visible)
    rows = np.arange(len(points))
    return np.concatenate([frames[:, None], points[rows, frames]], axis=1).astype(np.float32)


def select(start: Start, pick: torch.Tensor) -> Start:
    """The queries ``pick`` ``[n]`` of a one-clip start."""
    return Start(
        tuple(e[:, pick] for e in start.estimate),
        start.context[:, pick],
        start.windows[:, pick],
        start.matched[:, pick],
        start.seen[:, pick],
    )


def _batch(starts: list[Start]) -> Start:
    """Starts of several clips (same frame count and query count) as one batch."""
    return Start(
        tuple(torch.cat([s.estimate[k] for s in starts]) for k in range(3)),
        torch.cat([s.context for s in starts]),
        torch.cat([s.windows for s in starts]),
        torch.cat([s.matched for s in starts]),
        torch.cat([s.seen for s in starts]),
    )


def _aj(clip: CachedClip, output: tuple[np.ndarray, ...]) -> float:
    metrics = compute_tapvid_metrics(
        clip.queries[None][..., [0, 2, 1]],
        clip.occluded[None],
        clip.points[None],
        output[1][None],
        output[0][None],
        "first",
    )
    return float(metrics["average_jaccard"][0])


def make_validation(cache: ClipCache, config: RefinerTrainConfig) -> list[CachedClip]:
    """The validation clips (hard validation seeds, ``first`` queries)."""
    return [cache.get(VALIDATION_SEEDS[i], False, first=1.0) for i in range(config.n_validation)]


@torch.no_grad()
def validate(tracker: TwoStagePredictor, clips: list[CachedClip]) -> tuple[float, float]:
    """Mean ``first``-query average Jaccard on the validation clips of the refined tracks
    and of their initialisation."""
    size = (tracker.tapnet.size,) * 2
    refined = [_aj(c, tracker.output(tracker.refine(c.features, c.start), size)) for c in clips]
    initial = [_aj(c, tracker.output(c.start.estimate, size)) for c in clips]
    return float(np.mean(refined)), float(np.mean(initial))


def clip_seed(index: int, config: RefinerTrainConfig) -> tuple[int, bool]:
    """The scene seed of training clip ``index`` and whether it is a gentle scene."""
    gentle = bool(config.gentle_every) and index % config.gentle_every == config.gentle_every - 1
    return TRAIN_SEED_BASE + config.seed * 10**8 + index, gentle


def train_refiner(
    config: RefinerTrainConfig,
    out_dir: str | Path,
    cache_dir: str | Path,
    device: str | None = None,
    stop_at: int | None = None,
    minutes: float | None = None,
) -> Path:
    """Train (or resume) into ``out_dir`` with clips cached in ``cache_dir``; returns the
    path of the best checkpoint. ``stop_at`` (a step) or ``minutes`` (of this call) end the
    call early with the state saved, for time-boxed runs."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tapnet = TapNetPredictor(config.tapnet_checkpoint or DEFAULT_CHECKPOINT, device=device)
    net = tapnet.model.config
    refiner_config = config.refiner or RefinerConfig(
        net.feature_channels, net.stride, resolution=net.resolution
    )
    torch.manual_seed(config.seed)
    tracker = TwoStagePredictor(tapnet, Refiner(refiner_config))
    refiner = tracker.refiner
    optimiser = torch.optim.AdamW(
        refiner.parameters(),
        lr=config.learning_rate,
        betas=config.betas,
        weight_decay=config.weight_decay,
    )
    last_path, best_path = out_dir / "last.pt", out_dir / "best.pt"
    step, best = resume_training_state(last_path, refiner, optimiser, tapnet.device)
    cache = ClipCache(cache_dir, tracker, config)
    validation = make_validation(cache, config)
    train_config = asdict(config) | {"refiner": refiner_config.to_dict()}

    def save_best(score: float, initial: float) -> None:
        meta = {
            "step": step,
            "validation_aj": score,
            "initialisation_aj": initial,
            "train_config": train_config,
        }
        save_refiner(refiner, best_path, meta)

    if step == 0 and not best_path.exists():
        # The untrained refiner returns its initialisation: the best starts there, so a run
        # that never improves on it leaves no refiner worse than none.
        refiner.eval()
        best, initial = validate(tracker, validation)
        save_best(best, initial)

    def save_state() -> None:
        save_training_state(
            last_path, refiner, optimiser, step=step, best=best, train_config=train_config
        )

    end = config.steps if stop_at is None else min(stop_at, config.steps)
    started = saved_at = time.monotonic()
    bar = tqdm(total=config.steps, initial=step, desc="refiner", unit="step")
    refiner.train()
    while step < end:
        if minutes is not None and time.monotonic() - started > 60 * minutes:
            break
        rng = np.random.default_rng([config.seed, step])
        starts, points, occluded, features = [], [], [], []
        for i in range(config.batch_size):
            index = step * config.batch_size + i
            epoch, within = divmod(index, config.n_clips)
            order = np.random.default_rng([config.seed, epoch, 1]).permutation(config.n_clips)
            clip = cache.get(*clip_seed(int(order[within]), config))
            pick = rng.choice(len(clip.points), config.n_queries, replace=False)
            starts.append(select(clip.start, torch.from_numpy(pick)))
            points.append(torch.from_numpy(clip.points[pick]))
            occluded.append(torch.from_numpy(clip.occluded[pick]))
            features.append(clip.features)
        start = _batch(starts)
        for group in optimiser.param_groups:
            group["lr"] = learning_rate(step, config)
        estimates = refiner(torch.cat(features), start.windows, start.estimate, start.context)
        gt_points = torch.stack(points).to(tapnet.device)
        gt_occluded = torch.stack(occluded).to(tapnet.device)
        loss = refiner_loss(estimates, gt_points, gt_occluded, refiner_config)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(refiner.parameters(), config.grad_clip)
        optimiser.step()
        step += 1
        bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
        bar.update()
        if step % config.validate_every == 0 or step == config.steps:
            refiner.eval()
            score, initial = validate(tracker, validation)
            refiner.train()
            bar.write(
                f"step {step}: validation AJ {100 * score:.2f} (initialisation {100 * initial:.2f})"
            )
            if score > best:
                best = score
                save_best(score, initial)
        if time.monotonic() - saved_at > 60 * config.checkpoint_minutes:
            save_state()
            saved_at = time.monotonic()
    save_state()
    bar.close()
    refiner.eval()
    return best_path
