"""The track assist's shortest path is the exact optimum of the paper's objective.

Every case is checked against a brute-force dynamic programme over the full graph (every pixel
of frame i joined to every pixel of frame i + 1), on small grids where that is cheap, with each
of the solver's evaluation methods and upper bounds forced in turn.
"""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
import zarr
from hypothesis import given, settings
from hypothesis import strategies as st

import assist.shortest_path as sp
from assist.shortest_path import solve

# Thresholds that force one way of evaluating each frame's min-plus step (pushing stays bounded
# so that the huge discs of far-off-grid flows still go to the k-d tree); dense pushes also
# in calls of one state at a time.
METHODS = {
    "default": {"PUSH_LIMIT": sp.PUSH_LIMIT},
    "nearest": {"PUSH_LIMIT": -1.0},
    "push-dense": {"PUSH_LIMIT": 1e4, "SPARSE_LIMIT": math.inf},
    "push-dense-one-state-a-call": {"PUSH_LIMIT": 1e4, "SPARSE_LIMIT": math.inf, "_CHUNK": 1},
    "push-sparse": {"PUSH_LIMIT": 1e4, "SPARSE_LIMIT": -1.0},
}


def brute_force(flow: np.ndarray, start: tuple, end: tuple) -> float:
    """The optimum by exhaustive dynamic programming over all pixel pairs of each frame pair."""
    _, height, width, _ = flow.shape
    rows, cols = (a.ravel().astype(np.float64) for a in np.mgrid[0:height, 0:width])
    cost = np.full(height * width, np.inf)
    cost[start[2] * width + start[1]] = 0.0
    for k in range(start[0], end[0]):
        f = flow[k].reshape(-1, 2).astype(np.float64)
        gx, gy = cols + f[:, 0], rows + f[:, 1]
        pair = cost + (cols[:, None] - gx) ** 2 + (rows[:, None] - gy) ** 2  # [to, from]
        cost = pair.min(axis=1)
    return float(cost[end[2] * width + end[1]])


def objective(flow: np.ndarray, path: np.ndarray, t0: int) -> float:
    total = 0.0
    for i in range(len(path) - 1):
        col, row = path[i]
        step = path[i + 1] - path[i] - flow[t0 + i, row, col].astype(np.float64)
        total += float(step @ step)
    return total


def check(flow: np.ndarray, start: tuple, end: tuple, path: np.ndarray, cost: float) -> None:
    _, height, width, _ = flow.shape
    assert path.shape == (end[0] - start[0] + 1, 2)
    assert np.issubdtype(path.dtype, np.integer)
    assert tuple(path[0]) == start[1:] and tuple(path[-1]) == end[1:]
    assert (path >= 0).all() and (path[:, 0] < width).all() and (path[:, 1] < height).all()
    assert math.isclose(objective(flow, path, start[0]), cost, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(cost, brute_force(flow, start, end), rel_tol=1e-6, abs_tol=1e-9)


FLOW_STYLES = ("zero", "small", "large", "off-grid", "integer", "half-integer", "few-values")


@st.composite
def problems(draw: st.DrawFn) -> tuple[np.ndarray, tuple, tuple]:
    height, width = draw(st.integers(1, 7)), draw(st.integers(1, 7))
    gap = draw(st.integers(1, 6))
    n_flows = gap + draw(st.integers(0, 2))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    shape = (n_flows, height, width, 2)
    style = draw(st.sampled_from(FLOW_STYLES))
    if style == "zero":
        flow = np.zeros(shape)
    elif style == "small":
        flow = rng.normal(0.0, 0.7, shape)
    elif style == "large":
        flow = rng.normal(0.0, 6.0, shape)
    elif style == "off-grid":  # everything leaves the grid, some of it very far
        flow = rng.choice([-1.0, 1.0], shape) * rng.uniform(8.0, 5e4, shape)
    elif style == "integer":
        flow = rng.integers(-3, 4, shape).astype(np.float64)
    elif style == "half-integer":  # every pixel of a pair of neighbours costs the same: ties
        flow = rng.integers(-3, 4, shape) + 0.5
    else:
        flow = rng.choice([-2.5, -0.5, 0.0, 0.25, 1.0, 3.0], shape)
    t0 = draw(st.integers(0, n_flows - gap))

    def pixel(t: int) -> tuple:
        col = draw(st.one_of(st.sampled_from([0, width - 1]), st.integers(0, width - 1)))
        row = draw(st.one_of(st.sampled_from([0, height - 1]), st.integers(0, height - 1)))
        return (t, col, row)

    return flow.astype(np.float32), pixel(t0), pixel(t0 + gap)


@settings(max_examples=400, deadline=None)
@given(
    problem=problems(),
    method=st.sampled_from(sorted(METHODS)),
    band=st.sampled_from([0, 1, sp.BAND_RADIUS]),
    band_every=st.sampled_from([1, sp._BAND_EVERY]),
    first_pass=st.sampled_from([1e-3, 0.3, sp.FIRST_PASS]),
    reader=st.sampled_from(["numpy", "rectangles", "frames"]),
)
def test_matches_brute_force(
    problem: tuple, method: str, band: int, band_every: int, first_pass: float, reader: str
) -> None:
    """Whatever the band (the upper bound), how often the pass looks for a better bound
    through it, the first budget (how many passes fail) and how the flow is read."""
    flow, start, end = problem
    lazy = {"numpy": flow, "rectangles": Rectangles(flow), "frames": FramesOnly(flow)}[reader]
    patches = {"BAND_RADIUS": band, "_BAND_EVERY": band_every, "FIRST_PASS": first_pass}
    with mock.patch.multiple(sp, **patches, **METHODS[method]):
        path, cost = solve(lazy, start, end)
    check(flow, start, end, path, cost)


def smooth_flow(seed: int, n: int, height: int, width: int) -> np.ndarray:
    """Low-frequency flow of a few pixels per frame with fractional parts, as real flow has."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width]
    flow = np.empty((n, height, width, 2), dtype=np.float32)
    for k in range(n):
        for axis in range(2):
            a, b, c, phase = rng.normal(0.0, 1.0, 4)
            flow[k, ..., axis] = a + 0.8 * np.sin(b * cols / 9 + c * rows / 11 + phase)
    return flow


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("seed", range(4))
def test_medium_grid_with_drift(method: str, seed: int) -> None:
    """A 24x32 grid over 8 frames, the end clicked away from where the flow leads."""
    flow = smooth_flow(seed, 9, 24, 32)
    rng = np.random.default_rng(100 + seed)
    start = (1, int(rng.integers(32)), int(rng.integers(24)))
    end = (9, int(rng.integers(32)), int(rng.integers(24)))
    with mock.patch.multiple(sp, **METHODS[method]):
        path, cost = solve(flow, start, end)
    check(flow, start, end, path, cost)


def two_motions(seed: int, n: int, height: int, width: int) -> np.ndarray:
    """A panning background and a rectangle moving its own way (both a few pixels per frame,
    with fractional parts and noise): the states that ride the rectangle for a while and the
    background for the rest spread into a long streak, not a disc."""
    rng = np.random.default_rng(seed)
    flow = np.empty((n, height, width, 2), dtype=np.float32)
    flow[...] = rng.normal(0.0, 1.5, 2)
    r0, c0 = int(rng.integers(0, height // 2)), int(rng.integers(0, width // 2))
    flow[:, r0 : r0 + height // 2, c0 : c0 + width // 2] = rng.normal(0.0, 3.0, 2)
    return flow + rng.normal(0.0, 0.2, flow.shape).astype(np.float32)


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("seed", range(6))
def test_two_motions(method: str, seed: int) -> None:
    """A 28x36 grid over 10 frames with two motions, the end clicked where the flow leads
    from the start, a few pixels off."""
    flow = two_motions(seed, 10, 28, 36)
    rng = np.random.default_rng(200 + seed)
    start = (0, int(rng.integers(36)), int(rng.integers(28)))
    x, y = float(start[1]), float(start[2])
    for k in range(10):
        col, row = min(max(round(x), 0), 35), min(max(round(y), 0), 27)
        x, y = x + flow[k, row, col, 0], y + flow[k, row, col, 1]
    end = (10, min(max(round(x) + int(rng.integers(-3, 4)), 0), 35), min(max(round(y), 0), 27))
    with mock.patch.multiple(sp, **METHODS[method]):
        path, cost = solve(flow, start, end)
    check(flow, start, end, path, cost)


def test_optimum_far_outside_the_guide_band() -> None:
    """A cheap detour through a pixel 11 rows from the straight guide: ``(12, 0)`` to
    ``(13, 0)`` costs 1 and that pixel's flow lands exactly on the end; the straight path
    would cost about 265."""
    flow = np.zeros((2, 24, 24, 2), dtype=np.float32)
    flow[1, 0, 13] = (-1.0, 23.0)
    path, cost = solve(flow, (0, 12, 0), (2, 12, 23))
    assert cost == 1.0
    assert path.tolist() == [[12, 0], [13, 0], [12, 23]]
    check(flow, (0, 12, 0), (2, 12, 23), path, cost)


def test_follows_integer_flow_exactly() -> None:
    flow = np.zeros((5, 10, 12, 2), dtype=np.float32)
    flow[..., 0] = 2.0
    flow[..., 1] = -1.0
    path, cost = solve(flow, (0, 1, 8), (5, 11, 3))
    assert cost == 0.0
    assert path.tolist() == [[1 + 2 * i, 8 - i] for i in range(6)]


def test_zero_flow_spreads_a_jump_evenly() -> None:
    path, cost = solve(np.zeros((3, 1, 10, 2), dtype=np.float32), (0, 0, 0), (3, 9, 0))
    assert cost == 27.0  # three steps of 3 px
    assert path[:, 0].tolist() == [0, 3, 6, 9]


class FramesOnly:
    """Flow that supports only ``flow[i]`` and ``.shape``, recording which frames are read."""

    def __init__(self, flow: np.ndarray) -> None:
        self._flow = flow
        self.shape = flow.shape
        self.read: set[int] = set()

    def __getitem__(self, i: int) -> np.ndarray:
        if not isinstance(i, int):
            raise TypeError("frames only")
        self.read.add(i)
        return self._flow[i]


class Rectangles(FramesOnly):
    """Flow that supports ``flow[i]`` and ``flow[i, r0:r1, c0:c1]`` only (as a chunked store
    does), recording which frames are read."""

    def __getitem__(self, key: object) -> np.ndarray:
        if isinstance(key, tuple):
            i, rows, cols = key
            if not (isinstance(i, int) and isinstance(rows, slice) and isinstance(cols, slice)):
                raise TypeError("a frame and two slices only")
            self.read.add(i)
            return self._flow[i, rows, cols]
        return super().__getitem__(key)


@pytest.mark.parametrize("seed", range(3))
def test_lazy_flow_gives_the_same_answer_and_reads_only_the_gap(seed: int) -> None:
    flow = smooth_flow(seed, 12, 20, 25)
    start, end = (3, 4, 5), (9, 20, 14)
    expected_path, expected_cost = solve(flow, start, end)
    frames_only, rectangles = FramesOnly(flow), Rectangles(flow)
    for lazy in (frames_only, rectangles, zarr.array(flow, chunks=(1, 8, 8, 2))):
        path, cost = solve(lazy, start, end)
        assert cost == expected_cost
        assert (path == expected_path).all()
    assert frames_only.read <= set(range(3, 9))
    assert rectangles.read <= set(range(3, 9))


def test_a_strided_numpy_view_gives_the_same_answer() -> None:
    """Flow that is a view with gaps between its columns is read without copying a frame."""
    flow = smooth_flow(5, 8, 15, 18)
    strided = np.zeros((8, 15, 36, 2), dtype=np.float32)[:, :, ::2]
    strided[...] = flow
    assert not strided.flags.c_contiguous
    start, end = (1, 2, 3), (7, 15, 11)
    path, cost = solve(strided, start, end)
    expected_path, expected_cost = solve(flow, start, end)
    assert cost == expected_cost
    assert (path == expected_path).all()
    check(flow, start, end, path, cost)


def test_accepts_float64_flow_and_numpy_integers() -> None:
    flow = smooth_flow(0, 4, 6, 7).astype(np.float64)
    start, end = np.array([0, 1, 2]), (np.int32(4), np.int64(5), 3)
    path, cost = solve(flow, start, end)
    check(flow, tuple(int(v) for v in start), tuple(int(v) for v in end), path, cost)


GOOD = np.zeros((4, 5, 6, 2), dtype=np.float32)


@pytest.mark.parametrize(
    ("flow", "start", "end", "message"),
    [
        (np.zeros((4, 5, 6)), (0, 0, 0), (1, 0, 0), "shape"),
        (np.zeros((4, 5, 6, 3)), (0, 0, 0), (1, 0, 0), "shape"),
        (np.zeros((0, 5, 6, 2)), (0, 0, 0), (1, 0, 0), "at least one"),
        (np.zeros((4, 0, 6, 2)), (0, 0, 0), (1, 0, 0), "at least one"),
        ([[[[0.0, 0.0]]]], (0, 0, 0), (1, 0, 0), "shape"),
        (GOOD, (2, 0, 0), (2, 1, 1), "before"),
        (GOOD, (3, 0, 0), (1, 1, 1), "before"),
        (GOOD, (-1, 0, 0), (1, 0, 0), "outside 0..4"),
        (GOOD, (0, 0, 0), (5, 0, 0), "outside 0..4"),
        (GOOD, (0, 6, 0), (1, 0, 0), "outside the 6x5 grid"),
        (GOOD, (0, 0, 5), (1, 0, 0), "outside the 6x5 grid"),
        (GOOD, (0, 0, 0), (1, -1, 0), "outside the 6x5 grid"),
        (GOOD, (0, 0, 0), (1, 0, -1), "outside the 6x5 grid"),
        (GOOD, (0, 0.5, 0), (1, 0, 0), "integers"),
        (GOOD, (0, True, 0), (1, 0, 0), "integers"),
        (GOOD, (0, 0), (1, 0, 0), "integers"),
        (GOOD, (0, 0, 0, 0), (1, 0, 0), "integers"),
        (GOOD, 7, (1, 0, 0), "(t, col, row)"),
        (GOOD, (0, 0, 0), "abc", "integers"),
    ],
)
def test_rejects_bad_input(flow: object, start: object, end: object, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        solve(flow, start, end)


def test_rejects_non_finite_flow_it_needs() -> None:
    flow = GOOD.copy()
    flow[0, 2, 3] = (np.nan, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        solve(flow, (0, 3, 2), (2, 0, 0))


def test_rejects_frames_of_the_wrong_shape() -> None:
    class Transposed(FramesOnly):
        def __getitem__(self, i: int) -> np.ndarray:
            return super().__getitem__(i).T

    with pytest.raises(ValueError, match=r"shape \(2, 6, 5\)"):
        solve(Transposed(GOOD), (0, 0, 0), (1, 1, 1))


@settings(max_examples=100, deadline=None)
@given(problems())
def test_a_search_cut_off_at_once_returns_the_band_path(problem: tuple) -> None:
    """``max_seconds=0`` stops after the first frame: a gap of one frame is still solved
    exactly; a longer one raises SearchTooLarge with a real path from start to end whose cost
    is its objective, the optimum over the band, so no better than the true optimum."""
    flow, start, end = problem
    try:
        path, cost = solve(flow, start, end, max_seconds=0.0)
    except sp.SearchTooLarge as cut:
        _, height, width, _ = flow.shape
        path, cost = cut.path, cut.cost
        assert end[0] - start[0] >= 2
        assert tuple(path[0]) == start[1:] and tuple(path[-1]) == end[1:]
        assert (path >= 0).all() and (path[:, 0] < width).all() and (path[:, 1] < height).all()
        assert math.isclose(objective(flow, path, start[0]), cost, rel_tol=1e-9, abs_tol=1e-9)
        optimum = brute_force(flow, start, end)
        assert cost >= optimum or math.isclose(cost, optimum, rel_tol=1e-9, abs_tol=1e-9)
    else:
        check(flow, start, end, path, cost)


def test_clicks_far_off_the_flow_are_cut_off_at_max_seconds() -> None:
    flow = np.zeros((20, 120, 120, 2))  # a still scene; the end click is 80 px off the flow
    start, end = (0, 10, 10), (20, 90, 90)
    _, exact = solve(flow, start, end)
    with pytest.raises(sp.SearchTooLarge) as cut:
        solve(flow, start, end, max_seconds=0.0)
    assert objective(flow, cut.value.path, 0) == pytest.approx(cut.value.cost)
    assert cut.value.cost >= exact - 1e-9
    _, cost = solve(flow, start, end, max_seconds=60.0)
    assert cost == pytest.approx(exact)
