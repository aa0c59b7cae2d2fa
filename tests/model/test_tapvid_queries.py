"""Query sampling: hand-built videos, and the reference protocol's loop as an oracle."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from model.tapvid import sample_queries_first, sample_queries_strided


def _video(occluded: np.ndarray):
    """Tracks whose point n at frame t is (x, y) = (100 n + t, 1000 + 100 n + t)."""
    n, t = occluded.shape
    x = 100.0 * np.arange(n)[:, None] + np.arange(t)[None, :]
    points = np.stack([x, x + 1000.0], axis=-1).astype(np.float32)
    frames = np.zeros((t, 4, 6, 3), np.uint8)
    return occluded, points, frames


def test_strided_queries_every_visible_track_on_every_stride_frame():
    occluded = np.ones((3, 11), bool)
    occluded[0, [0, 5]] = False  # track 0: visible at 0 and 5, not at 10
    occluded[1, [3, 10]] = False  # track 1: visible at 10 (3 is not a query frame)
    occluded[2, [0, 10]] = False  # track 2: visible at 0 and 10
    occ, points, frames = _video(occluded)
    out = sample_queries_strided(occ, points, frames, query_stride=5)
    # ordered by query frame, then by track
    np.testing.assert_array_equal(out["trackgroup"], [[0, 2, 0, 1, 2]])
    np.testing.assert_array_equal(
        out["query_points"][0],
        [
            [0, 1000, 0],  # (t, y, x) of track 0 at frame 0
            [0, 1200, 200],
            [5, 1005, 5],
            [10, 1110, 110],
            [10, 1210, 210],
        ],
    )
    np.testing.assert_array_equal(out["target_points"][0], points[[0, 2, 0, 1, 2]])
    np.testing.assert_array_equal(out["occluded"][0], occluded[[0, 2, 0, 1, 2]])
    assert out["video"].shape == (1, 11, 4, 6, 3)
    assert out["query_points"].shape == (1, 5, 3)
    assert out["target_points"].shape == (1, 5, 11, 2)
    assert out["occluded"].shape == (1, 5, 11)
    assert out["occluded"].dtype == np.bool_


def test_first_queries_drop_never_visible_tracks():
    occluded = np.ones((3, 6), bool)
    occluded[0, 4:] = False  # first visible at 4
    occluded[2, [1, 3]] = False  # first visible at 1; track 1 never visible
    occ, points, frames = _video(occluded)
    out = sample_queries_first(occ, points, frames)
    np.testing.assert_array_equal(out["query_points"][0], [[4, 1004, 4], [1, 1201, 201]])
    np.testing.assert_array_equal(out["target_points"][0], points[[0, 2]])
    np.testing.assert_array_equal(out["occluded"][0], occluded[[0, 2]])
    assert "trackgroup" not in out
    assert out["video"].shape == (1, 6, 4, 6, 3)


def test_no_queries_gives_empty_arrays():
    occ, points, frames = _video(np.ones((2, 7), bool))
    for out in (
        sample_queries_first(occ, points, frames),
        sample_queries_strided(occ, points, frames),
    ):
        assert out["query_points"].shape == (1, 0, 3)
        assert out["target_points"].shape == (1, 0, 7, 2)
        assert out["occluded"].shape == (1, 0, 7)


@pytest.mark.parametrize("stride", [0, -5, 2.5])
def test_bad_stride_is_rejected(stride):
    with pytest.raises(ValueError, match="query_stride"):
        sample_queries_strided(*_video(np.zeros((1, 4), bool)), query_stride=stride)


def test_bad_shapes_are_rejected():
    occ, points, frames = _video(np.zeros((2, 5), bool))
    with pytest.raises(ValueError, match="target_points"):
        sample_queries_first(occ, points[:, :4], frames)
    with pytest.raises(ValueError, match="frames"):
        sample_queries_first(occ, points, frames[:4])
    with pytest.raises(ValueError, match="bool"):
        sample_queries_strided(occ.astype(np.uint8), points, frames)


def _reference_strided(occluded, points, stride):
    """The protocol as a loop: for each stride frame, every visible track in index order."""
    queries, groups = [], []
    for t in range(0, occluded.shape[1], stride):
        for n in range(occluded.shape[0]):
            if not occluded[n, t]:
                queries.append((t, points[n, t, 1], points[n, t, 0]))
                groups.append(n)
    return np.array(queries, np.float64).reshape(-1, 3), np.array(groups, np.int64)


@settings(max_examples=60, deadline=None)
@given(
    occluded=arrays(np.bool_, st.tuples(st.integers(0, 5), st.integers(1, 13))),
    stride=st.integers(1, 6),
)
def test_strided_matches_the_protocol_loop(occluded, stride):
    occ, points, frames = _video(occluded)
    out = sample_queries_strided(occ, points, frames, query_stride=stride)
    queries, groups = _reference_strided(occluded, points, stride)
    np.testing.assert_array_equal(out["query_points"][0], queries)
    np.testing.assert_array_equal(out["trackgroup"][0], groups)
    np.testing.assert_array_equal(out["target_points"][0], points[groups])
    np.testing.assert_array_equal(out["occluded"][0], occluded[groups])


@settings(max_examples=60, deadline=None)
@given(occluded=arrays(np.bool_, st.tuples(st.integers(0, 5), st.integers(1, 13))))
def test_first_queries_are_visible_and_first(occluded):
    occ, points, frames = _video(occluded)
    out = sample_queries_first(occ, points, frames)
    kept = np.flatnonzero(~occluded.all(axis=1))
    np.testing.assert_array_equal(out["target_points"][0], points[kept])
    for (t, y, x), n in zip(out["query_points"][0], kept, strict=True):
        t = int(t)
        assert not occluded[n, t] and occluded[n, :t].all()
        assert (x, y) == tuple(points[n, t])
