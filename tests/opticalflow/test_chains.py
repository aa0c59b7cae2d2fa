"""The flow stage (``opticalflow.chains``) on hand-made flow: a constant translation is
followed exactly both ways, a point that leaves the image is occluded there, a stretch where
the backward flow disagrees is flagged, a lost point is re-found at a trusted anchor, and a
stored flow (``FlowStore``, read in windows) gives what its arrays give."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from opticalflow.chains import chain_flow
from opticalflow.store import FlowStore

T, H, W = 10, 32, 48
SHIFT = np.array([1.5, -0.5])  # px per frame, (dx, dy)


def _translation() -> tuple[np.ndarray, np.ndarray]:
    """``forward`` / ``backward`` ``[T-1, H, W, 2]`` of a scene moving by ``SHIFT``."""
    forward = np.broadcast_to(SHIFT, (T - 1, H, W, 2)).copy()
    return forward, -forward


def test_constant_translation_is_exact_both_ways() -> None:
    forward, backward = _translation()
    queries = np.array([[0, 3.0, 20.0], [4, 20.25, 10.5], [9, 30.0, 12.0]])
    tracks = chain_flow(forward, backward, queries)
    t = np.arange(T)
    for (t0, x, y), points in zip(queries, tracks.points, strict=True):
        expected = np.array([x, y]) + (t - t0)[:, None] * SHIFT
        assert np.allclose(points, expected, atol=1e-9)
    assert not tracks.occluded.any() and not tracks.anchored.any()
    assert np.allclose(tracks.error, 0)


def test_a_point_leaving_the_image_is_occluded_there() -> None:
    forward, backward = _translation()
    tracks = chain_flow(forward, backward, np.array([[2, 44.0, 16.0]]))  # x = 44 + 1.5 (t - 2)
    x = tracks.points[0, :, 0]
    assert np.array_equal(tracks.occluded[0], x >= W)
    assert tracks.occluded[0].tolist() == [False] * 5 + [True] * 5  # 48.5 at t = 5


def test_an_inconsistent_stretch_is_flagged() -> None:
    forward, backward = _translation()
    backward[5:7] = 0  # frames 6 and 7 do not lead back: the point was lost entering them
    tracks = chain_flow(forward, backward, np.array([[0, 10.0, 16.0], [9, 30.0, 16.0]]))
    flagged = [False] * 6 + [True] * 2 + [False] * 2
    assert tracks.inconsistent[0].tolist() == flagged  # forward: the step into 6 and into 7
    assert np.allclose(tracks.error[0, 6:8], np.hypot(*SHIFT))
    # Backward from frame 9 the steps into 6 and 5 use the zero backward flow (the point
    # stands still over 7 -> 6 -> 5) and the forward flow does not undo them: 6, 5 flagged.
    assert tracks.inconsistent[1].tolist() == [False] * 5 + [True] * 2 + [False] * 3
    assert np.allclose(tracks.points[1, 5], tracks.points[1, 7])


def test_a_lost_point_jumps_to_the_first_trusted_anchor() -> None:
    forward, backward = _translation()
    backward[3] = 0  # the step into frame 4 fails
    queries = np.array([[0, 10.0, 16.0]])
    anchors = np.full((1, T, 2), 5.0)
    anchors[0, :, 0] = np.arange(T) + 0.5  # somewhere else, known exactly
    trusted = np.zeros((1, T), bool)
    trusted[0, [2, 6]] = True  # frame 2: not lost yet, so ignored
    tracks = chain_flow(forward, backward, queries, anchors, trusted)
    assert tracks.anchored[0].tolist() == [i == 6 for i in range(T)]
    plain = chain_flow(forward, backward, queries)
    assert np.array_equal(tracks.points[0, :6], plain.points[0, :6])
    t = np.arange(6, T)
    assert np.allclose(tracks.points[0, 6:], anchors[0, 6] + (t - 6)[:, None] * SHIFT)
    assert tracks.inconsistent[0].tolist() == [i == 4 for i in range(T)]


def test_a_stored_flow_chains_as_its_arrays(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    forward = gaussian_filter(rng.normal(0, 20, (T - 1, H, W, 2)), (0, 4, 4, 0))
    backward = -forward + rng.normal(0, 0.3, forward.shape)
    store = FlowStore.create(tmp_path / "flow", T - 1, H, W, block=16)
    for i in range(T - 1):
        store.write("forward", i, forward[i])
        store.write("backward", i, backward[i])
    store.mark_complete()
    queries = np.stack([rng.integers(0, T, 12), rng.uniform(0, W, 12), rng.uniform(0, H, 12)], 1)
    stored = chain_flow(store.forward, store.backward, queries)
    arrays = chain_flow(store.forward[0 : T - 1], store.backward[0 : T - 1], queries)
    assert np.array_equal(stored.points, arrays.points)
    assert np.array_equal(stored.inconsistent, arrays.inconsistent)
    assert 0 < stored.inconsistent.mean() < 1  # the noise fails some checks, not all


def _biased(n_frames: int, bias: float) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive flow of a scene moving 1 px/frame in x, read as ``1 + bias`` both ways
    (consistent, so every step passes the check, and a chain drifts by ``bias`` a frame)."""
    forward = np.zeros((n_frames - 1, H, 4 * W, 2))
    forward[..., 0] = 1 + bias
    return forward, -forward


def _skip(n_frames: int, k: int, back_error: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact flow between frames ``k`` apart (the backward one off by ``back_error`` px)."""
    forward = np.zeros((n_frames - k, H, 4 * W, 2))
    forward[..., 0] = k
    backward = -forward
    backward[..., 0] += back_error
    return forward, backward


def test_skips_pull_a_drifting_chain_back_both_ways() -> None:
    n_frames = 40
    forward, backward = _biased(n_frames, 0.1)
    queries = np.array([[0, 20.0, 16.0], [39, 100.0, 16.0]])
    plain = chain_flow(forward, backward, queries)
    skipped = chain_flow(forward, backward, queries, skips={8: _skip(n_frames, 8)})
    t = np.arange(n_frames)
    truth = [20.0 + t, 100.0 - (39 - t)]
    for i in range(2):
        assert np.abs(plain.points[i, :, 0] - truth[i]).max() == pytest.approx(3.9)
        drift = np.abs(skipped.points[i, :, 0] - truth[i])
        assert drift.max() <= 0.7 + 1e-9  # at most 7 biased steps after an exact skip
        assert np.allclose(skipped.points[i, :, 1], 16.0)
    assert skipped.points[0, 32, 0] == pytest.approx(52.0)  # four skips of 8
    assert skipped.points[1, 7, 0] == pytest.approx(68.0)  # four skips back from frame 39
    assert not skipped.occluded.any()


def test_a_skip_that_fails_the_check_is_not_taken() -> None:
    n_frames = 40
    forward, backward = _biased(n_frames, 0.1)
    queries = np.array([[0, 20.0, 16.0]])
    plain = chain_flow(forward, backward, queries)
    skipped = chain_flow(forward, backward, queries, skips={8: _skip(n_frames, 8, 3.0)})
    np.testing.assert_array_equal(skipped.points, plain.points)
    assert not skipped.inconsistent.any()


def test_a_span_chains_only_its_frames_as_the_sliced_flow_would() -> None:
    rng = np.random.default_rng(3)
    forward = gaussian_filter(rng.normal(0, 2, (T - 1, H, W, 2)), (0, 3, 3, 0))
    backward = -forward + rng.normal(0, 0.05, forward.shape)
    skip = np.stack([forward[i : i + 3].sum(axis=0) for i in range(T - 3)])
    skips = {3: (skip, -skip)}
    queries = np.array([[4, 20.0, 12.0], [6, 30.5, 20.0]])
    tracks = chain_flow(forward, backward, queries, skips=skips, span=(3, 8))
    sliced = chain_flow(
        forward[3:8], backward[3:8], queries - [3, 0, 0], skips={3: (skip[3:6], -skip[3:6])}
    )
    assert np.allclose(tracks.points[:, 3:9], sliced.points)
    assert np.array_equal(tracks.inconsistent[:, 3:9], sliced.inconsistent)
    assert np.allclose(tracks.points[:, :3], queries[:, None, 1:])  # left at the query
    assert np.allclose(tracks.points[:, 9:], queries[:, None, 1:])
    with pytest.raises(ValueError, match="span"):
        chain_flow(forward, backward, queries, span=(5, T))
    assert chain_flow(forward, backward, np.zeros((0, 3))).points.shape == (0, T, 2)
