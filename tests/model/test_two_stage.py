"""The two-stage tracker (``model.two_stage``) with the shipped TAP-Net and an untrained
refiner, on small synthetic videos of both scene sets: the contract of
``TapNetPredictor.predict``, the chain exactly until the flow first loses a point, and on
the frames the truth says are visible at least as accurate as chaining alone."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch

from model.config import RefinerConfig, TapNetConfig
from model.network import TapNet
from model.refiner import Refiner
from model.tapnet import TapNetPredictor
from model.two_stage import TwoStagePredictor
from opticalflow.chains import chain_flow
from opticalflow.fields import ArrayFlow
from scenes.gentle import make_video
from scenes.hard import make_video as make_hard
from tests.model.test_tapnet import OneHotCells

SIZE, FRAMES, TRACKS = 128, 16, 20
CAP_PX = 16  # errors are capped here, so a few lost points do not decide the comparison


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def predictor() -> TwoStagePredictor:
    return TwoStagePredictor(TapNetPredictor(device="cpu"))


def _videos() -> Iterator[tuple[np.ndarray, object]]:
    """Frames and ground truth of gentle scenes 0-2 and hard scene 0 (a hard one takes a few
    seconds to render: motion blur averages several steps per frame)."""
    for make, seed in ((make_video, 0), (make_video, 1), (make_video, 2), (make_hard, 0)):
        video = make(seed, FRAMES, SIZE, SIZE)
        yield video.frames, video.sample_tracks(TRACKS, np.random.default_rng(seed))


def test_the_contract_and_the_flow_computed_when_not_given(predictor: TwoStagePredictor) -> None:
    video = make_video(0, 8, 64, 96)
    queries = video.sample_tracks(5, np.random.default_rng(0)).queries
    points, occluded, confidence = predictor.predict(video.frames, queries)
    assert points.shape == (5, 8, 2) and occluded.shape == confidence.shape == (5, 8)
    assert points.dtype == confidence.dtype == np.float32 and occluded.dtype == np.bool_
    assert np.array_equal(occluded, confidence < 0.5)
    given = predictor.predict(video.frames, queries, predictor.compute_flow(video.frames))
    for a, b in zip(given, (points, occluded, confidence), strict=True):
        assert np.array_equal(a, b)


def test_a_refiner_for_other_features_is_refused() -> None:
    with pytest.raises(ValueError, match="does not read"):
        TwoStagePredictor(TapNetPredictor(device="cpu"), Refiner(RefinerConfig(stride=4)))


def test_the_global_match_re_finds_a_point_the_flow_lost() -> None:
    # TAP-Net whose features are one-hot per 8-px cell of a 64x64 frame, so its match is
    # the query's own cell centre in every frame, seen as visible.
    network = TapNet(TapNetConfig(resolution=64, width=0.25))
    network.backbone = OneHotCells()
    network.heads.pick_cost_peak(60.0)
    torch.nn.init.constant_(network.heads.occlusion_out.bias, -10.0)
    tracker = TwoStagePredictor(TapNetPredictor(device="cpu", model=network))
    # The point stands still, but the flow throws it 12 px right entering frame 4 and the
    # backward flow does not bring it back: lost there, where the query's cell is matched.
    forward = np.zeros((7, 64, 64, 2))
    forward[3, ..., 0] = 12.0
    backward = np.zeros_like(forward)
    query = np.array([[0, 20.0, 28.0]])  # the centre of cell (row 3, col 2)
    flow = ArrayFlow(forward, backward)
    points, occluded, _ = tracker.predict(np.zeros((8, 64, 64, 3), np.uint8), query, flow)
    assert chain_flow(forward, backward, query).points[0, 4:, 0].tolist() == [32.0] * 4
    assert np.allclose(points[0], [20.0, 28.0], atol=1e-4)  # back on it from frame 4 on
    assert not occluded.any()


def test_untrained_it_is_the_chain_until_the_flow_loses_the_point_and_no_worse_overall(
    predictor: TwoStagePredictor,
) -> None:
    staged_errors, chained_errors = [], []
    for frames, truth in _videos():
        flow = predictor.compute_flow(frames)
        points, occluded, _ = predictor.predict(frames, truth.queries, flow)
        chained = chain_flow(flow.forward, flow.backward, truth.queries)
        for i, t0 in enumerate(truth.queries[:, 0].astype(int)):
            lost = np.flatnonzero(chained.inconsistent[i])
            after = lost[lost > t0].min(initial=FRAMES) if len(lost) else FRAMES
            before = lost[lost < t0].max(initial=-1) if len(lost) else -1
            span = slice(before + 1, after)  # both ways from the query until a failed check
            assert np.allclose(points[i, span], chained.points[i, span], atol=1e-3)
            assert np.array_equal(occluded[i, span], chained.occluded[i, span])
        visible = ~truth.occluded
        for errors, xy in ((staged_errors, points), (chained_errors, chained.points)):
            errors.append(np.linalg.norm(xy - truth.points, axis=-1)[visible])
    staged = np.minimum(np.concatenate(staged_errors), CAP_PX).mean()
    chained = np.minimum(np.concatenate(chained_errors), CAP_PX).mean()
    assert staged <= chained + 1e-4  # the predictor returns float32 points
