"""Refiner training (``model.refiner_training``) on tiny clips of both scene sets with the
shipped TAP-Net: the cache holds the tracker's own initialisation, a short run lowers the
loss on its clips, a run stopped and resumed ends exactly where an uninterrupted one does,
and the best checkpoint is never worse on validation than the untrained refiner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from model.refiner import Refiner, load_refiner, refiner_loss
from model.refiner_training import ClipCache, RefinerTrainConfig, clip_seed, train_refiner
from model.tapnet import TapNetPredictor
from model.two_stage import TwoStagePredictor
from opticalflow.fields import ArrayFlow
from scenes.hard import make_video as make_hard

CONFIG = RefinerTrainConfig(
    steps=8,
    n_clips=2,
    batch_size=1,
    n_frames=6,
    n_queries=8,
    pool=16,
    gentle_every=2,
    learning_rate=1e-2,
    warmup_steps=1,
    validate_every=4,
    n_validation=1,
)


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("clips")


@pytest.fixture(scope="module")
def tracker() -> TwoStagePredictor:
    return TwoStagePredictor(TapNetPredictor(device="cpu"))


def _loss(refiner: Refiner, cache: ClipCache) -> float:
    """The refiner's loss over every query of the training clips."""
    total = 0.0
    for index in range(CONFIG.n_clips):
        clip = cache.get(*clip_seed(index, CONFIG))
        with torch.no_grad():
            out = refiner(
                clip.features, clip.start.windows, clip.start.estimate, clip.start.context
            )
        truth = torch.from_numpy(clip.points)[None], torch.from_numpy(clip.occluded)[None]
        total += float(refiner_loss(out, *truth, refiner.config))
    return total


def test_the_cache_holds_the_trackers_initialisation(
    cache_dir: Path, tracker: TwoStagePredictor
) -> None:
    cache = ClipCache(cache_dir, tracker, CONFIG)
    seed, gentle = clip_seed(0, CONFIG)
    assert not gentle and clip_seed(1, CONFIG)[1]  # every 2nd clip a gentle scene
    clip = cache.get(seed, gentle)
    video = make_hard(seed, CONFIG.n_frames, 256, 256, codec=CONFIG.codec)
    flow = tracker.compute_flow(video.frames)
    assert isinstance(flow, ArrayFlow)
    start = tracker.initialise(tracker.features(video.frames), flow, clip.queries, (256, 256))
    assert np.array_equal(
        clip.occluded, video.sample_tracks(16, np.random.default_rng(seed)).occluded
    )
    assert torch.allclose(clip.start.estimate[0], start.estimate[0], atol=1e-3)
    assert torch.equal(clip.start.estimate[1], start.estimate[1])
    assert clip.start.context.shape == (1, CONFIG.pool, CONFIG.n_frames, 3)


def test_a_short_run_lowers_the_loss_and_resuming_gives_the_same_weights(
    cache_dir: Path, tracker: TwoStagePredictor, tmp_path: Path
) -> None:
    train_refiner(CONFIG, tmp_path / "straight", cache_dir, "cpu")
    train_refiner(CONFIG, tmp_path / "resumed", cache_dir, "cpu", stop_at=3)
    assert torch.load(tmp_path / "resumed" / "last.pt", weights_only=False)["step"] == 3
    train_refiner(CONFIG, tmp_path / "resumed", cache_dir, "cpu")
    straight, _ = load_refiner(tmp_path / "straight" / "last.pt")
    resumed, _ = load_refiner(tmp_path / "resumed" / "last.pt")
    theirs = resumed.state_dict()
    for name, weights in straight.state_dict().items():
        assert torch.equal(weights, theirs[name]), name
    cache = ClipCache(cache_dir, tracker, CONFIG)
    assert _loss(straight, cache) < 0.95 * _loss(Refiner(straight.config), cache)
    assert (tmp_path / "straight" / "best.pt").exists()
    _, best = load_refiner(tmp_path / "straight" / "best.pt")
    assert best["validation_aj"] >= best["initialisation_aj"]  # never worse than no refiner
