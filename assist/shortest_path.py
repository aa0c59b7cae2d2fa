"""The track assist's exact shortest path (TAP-Vid paper, section "Track Assist Algorithm").

``solve(flow, start, end)`` returns the integer pixel path ``rho`` from ``start`` to ``end``
that minimises ``sum_i ||(rho_{i+1} - rho_i) - flow[i, rho_i.row, rho_i.col]||^2`` over the
layered graph in which every pixel of frame ``i`` is joined to every pixel of frame ``i + 1``,
together with that minimum. It is the one place that solves this problem; the paper used "a
form of Dijkstra", this is a forward dynamic programme with exact pruning.

Why the answer is exact. Let ``D_k(q)`` be the least cost of reaching pixel ``q`` at frame
``k`` and ``g_k(p) = p + flow[k, p]``, so ``D_{k+1}(q) = min_p D_k(p) + ||q - g_k(p)||^2``.

1. A forward pass with budgets ``tau_k`` that never increase from frame to frame keeps, at
   each frame ``k``, exactly the states with ``D_k(q) <= tau_k``, and their values are exact
   by induction: the best predecessor ``p`` of such a state has ``D_k(p) <= D_{k+1}(q) <=
   tau_{k+1} <= tau_k`` (costs never decrease along a path), so it was kept, and ``q`` lies
   in the disc ``||q - g_k(p)||^2 <= tau_k - D_k(p)`` on which every kept ``p`` is
   evaluated. Every state of an optimal path has ``D <= OPT``; so if every budget is at least
   the optimum, the pass reaches the end with the optimum, and if it reaches the end with a
   value ``<= tau`` of its last frame, that value (the cost of a real path, so ``>= OPT``) is
   the optimum. Arg-min backtracking through the kept states yields a path attaining it.
2. Upper bounds: any real path's cost ``U`` is ``>= OPT``, so every budget may be cut to
   ``U``, and a pass whose budgets are all ``>= U`` always succeeds. The first ``U`` is the
   optimum within a narrow band around a flow-following guide path. During a pass, every few
   frames, a kept state ``q`` inside the band gives another: its exact ``D_k(q)`` plus the
   band's least cost from ``q`` to the end (computed backwards once, over the band only),
   which is tighter wherever the search found a better way into the band. Passes start from
   a budget estimated from the guide (usually above ``U``, so one pass with ``tau = U``) and
   double it until one succeeds (a failed pass that reached the end lowers ``U`` too), so a
   poor guide costs a few passes, never exactness.

No lower bound on the cost to go is used, deliberately: no exact method may skip a state with
``D_k(q)`` below the optimum. Were its flow never read, it could as well land exactly on a
pixel of frame ``k + 1`` whose flow was not read either, and so on to the end, each step free:
a path cheaper than the optimum that the method cannot have ruled out. (A bound that holds
for every unread pixel would need every pixel of the frames read: 2M per 1080p frame, far
more than the search reads.) The work is the number of those states (on the 100-frame 1080p
gaps of ``benchmarks/assist_speed.py`` the passes keep within 1 % of the states with ``D_k(q)
<= OPT``: the budget is already as low as it can be), so what is left to make fast is the
work per state. Each frame's min-plus step is evaluated either by pushing every kept state
onto the pixels of the square around its disc (when discs are small; values above the budget
are dropped, so a push beyond the disc changes nothing), in compiled loops (numba: a push
costs a nanosecond or two), or by an exact nearest-neighbour query (when they are large):
``D + ||q - g||^2`` is the squared distance from ``(q, 0)`` to ``(g, sqrt(D))`` in 3-D, which
a k-d tree answers in logarithmic time.

The work can still be large when a click lies far from where the flow leads (the kept states
grow with the square of that distance); ``max_seconds`` caps it, and the caller then gets the
band's path (2.) instead of the optimum, with an exception that says so.

A numpy array is indexed at the pixels the search needs. Other flow is read one rectangle per
frame (``flow[k, r0:r1, c0:c1]``), so a memory-mapped or chunked array (zarr, h5py) is read
only where the search goes; an object that supports only ``flow[k]`` (returning ``[H, W,
2]``) is read one whole frame at a time.
"""

from __future__ import annotations

import math
import operator
import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from scipy.spatial import cKDTree

Point = tuple[int, int, int]
"""``(t, col, row)``: a frame index and a pixel's array indices."""

BAND_RADIUS = 4
"""Half-size, per axis, of the window around the guide path at each frame (moved inside the
grid near its edges): the band whose optimum is the first upper bound."""
FIRST_PASS = 2.0
"""The first pass's budget, as a multiple of the guide's estimate of the optimum (plus 1)."""
PUSH_LIMIT = 256.0
"""Push kept states onto their discs while that costs at most this many pushes per pixel of
their bounding box; above it, use the k-d tree (whose cost does not grow with the disc size:
about a microsecond a pixel, against a nanosecond or two a push)."""
SPARSE_LIMIT = 8.0
"""Collect pushes in a dense array over the discs' bounding box unless it has more than this
many pixels per push (scattered states), in which case the pushes are listed and sorted."""

_RELATIVE_SLACK = 1e-9  # the pruning bound is U * (1 + this) + this, above float rounding
_MARGIN = 1e-6  # px added to each disc's radius and half-chords against float rounding
_CHUNK = 1 << 14  # states pushed in one compiled call between two looks at the clock
_BAND_EVERY = 4  # frames between two looks for a better bound through the band
_QUERY_CHUNK = 1 << 13  # k-d tree queries between two looks at the clock


@dataclass(frozen=True)
class _Layer:
    """The kept states of one frame: pixels, cost-to-come, and where their flow leads
    (``g = pixel + flow``)."""

    cols: np.ndarray
    rows: np.ndarray
    cost: np.ndarray
    gx: np.ndarray
    gy: np.ndarray


def solve(
    flow: Any, start: Point, end: Point, max_seconds: float | None = None
) -> tuple[np.ndarray, float]:
    """The least-cost pixel path from ``start`` to ``end`` under the paper's objective.

    ``flow``: ``[T-1, H, W, 2]`` (float32 or any real dtype), ``flow[i, row, col] = (dx, dy)``;
    a numpy array, or any object with ``.shape`` whose ``flow[i]`` (and, preferably,
    ``flow[i, r0:r1, c0:c1]``) returns numpy-convertible arrays. Only frames
    ``start.t .. end.t - 1`` are read. ``start``/``end``: ``(t, col, row)`` integers,
    ``start.t < end.t``. Returns ``path``, int64 ``[end.t - start.t + 1, 2]`` of ``(col, row)``
    with ``path[0] = start[1:]`` and ``path[-1] = end[1:]``, and ``cost``, its objective value.

    ``max_seconds`` bounds the work: when the search runs longer than that (clicks far off the
    flow make it grow with the square of their distance from it), it stops after the frame at
    hand and raises :class:`SearchTooLarge`, carrying the best path within the band around the
    guide. ``max_seconds=0`` always stops after one frame: the band's path, deterministically.
    Raises ``ValueError`` for malformed input or non-finite flow values where they are needed.
    """
    start, end, width, height = _check_inputs(flow, start, end)
    frames = _FlowFrames(flow, width, height)
    guide, estimate = _guide(frames, start, end, width, height)
    band = _Band(frames, guide, start, width, height)
    bound = band.cost * (1 + _RELATIVE_SLACK)
    tau = FIRST_PASS * (estimate + 1.0)
    deadline = math.inf if max_seconds is None else time.perf_counter() + max_seconds
    while True:
        try:
            layers, tau, bound = _forward(frames, start, end, tau, bound, band, deadline)
        except _PastDeadline:
            path, cost = band.path()
            raise SearchTooLarge(path, cost, max_seconds or 0.0) from None
        if layers is not None:
            path, cost = _backtrack(layers, end)
            if cost <= tau:
                return path, cost
            bound = min(bound, cost * (1 + _RELATIVE_SLACK))  # a real path's cost
        tau *= 2.0


class SearchTooLarge(Exception):
    """The exact search ran past ``max_seconds``. ``path`` and ``cost`` are the best path
    within ``BAND_RADIUS`` of the guide: a real path, not necessarily the optimum."""

    def __init__(self, path: np.ndarray, cost: float, max_seconds: float) -> None:
        super().__init__(f"the exact search took longer than {max_seconds:g} s")
        self.path, self.cost = path, cost


class _PastDeadline(Exception):
    """Raised inside the search when ``time.perf_counter()`` has passed its deadline."""


def _on_time(deadline: float) -> None:
    if time.perf_counter() > deadline:
        raise _PastDeadline


def _check_inputs(flow: Any, start: Any, end: Any) -> tuple[Point, Point, int, int]:
    shape = getattr(flow, "shape", None)
    if shape is None or len(shape) != 4 or shape[3] != 2:
        raise ValueError(f"flow must have shape [T-1, H, W, 2], got {shape!r}")
    n_flows, height, width = (int(n) for n in shape[:3])
    if min(n_flows, height, width) < 1:
        raise ValueError(f"flow must hold at least one 1x1 frame, got shape {tuple(shape)}")
    start, end = _point("start", start), _point("end", end)
    if start[0] >= end[0]:
        raise ValueError(f"start.t must be before end.t, got {start[0]} and {end[0]}")
    if start[0] < 0 or end[0] > n_flows:
        raise ValueError(
            f"frames {start[0]}..{end[0]} are outside 0..{n_flows} (the video of this flow has "
            f"{n_flows + 1} frames)"
        )
    for name, (_, col, row) in (("start", start), ("end", end)):
        if not (0 <= col < width and 0 <= row < height):
            raise ValueError(f"{name} (col {col}, row {row}) is outside the {width}x{height} grid")
    return start, end, width, height


def _point(name: str, value: Any) -> Point:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be (t, col, row), got {value!r}") from None
    if len(items) != 3 or any(isinstance(v, bool | np.bool_) for v in items):
        raise ValueError(f"{name} must be three integers (t, col, row), got {value!r}")
    try:
        t, col, row = (operator.index(v) for v in items)
    except TypeError:
        raise ValueError(f"{name} must be three integers (t, col, row), got {value!r}") from None
    return t, col, row


class _FlowFrames:
    """Reads flow at given pixels of one frame as float64: a numpy array by indexing it at
    those pixels, any other array through one rectangle per call."""

    def __init__(self, flow: Any, width: int, height: int) -> None:
        self._flow = flow
        self.width, self.height = width, height
        self._frame_shape = (height, width, 2)
        self._numpy = isinstance(flow, np.ndarray)
        contiguous = self._numpy and flow.flags.c_contiguous
        self._pixels = flow.reshape(flow.shape[0], -1, 2) if contiguous else None  # a view
        self._rectangles: bool | None = None  # known at the first read of a non-numpy array
        self._cached: tuple[int, np.ndarray] | None = None

    def at(self, k: int, cols: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dx, dy)`` of ``flow[k]`` at pixels ``(cols, rows)`` (int arrays, in the grid)."""
        if self._pixels is not None:  # one row per pixel: a 1-D take is the fastest gather
            values = self._pixels[k].take(rows * self.width + cols, axis=0).astype(np.float64)
        elif self._numpy:
            values = self._flow[k, rows, cols].astype(np.float64)
        else:
            values = self._block(k, cols, rows)
        if not np.isfinite(values).all():
            bad = rows[~np.isfinite(values).all(axis=1)]
            raise ValueError(
                f"flow[{k}] has non-finite values within rows {bad.min()}..{bad.max()}"
            )
        return values[:, 0], values[:, 1]

    def targets(self, k: int, cols: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the flow of frame ``k`` leads pixels ``(cols, rows)``: ``g = pixel + flow``."""
        if self._pixels is not None:
            gx, gy, finite = _targets(self._pixels[k], cols, rows, self.width)
            if finite:
                return gx, gy
        fx, fy = self.at(k, cols, rows)  # raises if non-finite
        return cols + fx, rows + fy

    def pixel(self, k: int, col: int, row: int) -> tuple[float, float]:
        """``(dx, dy)`` of ``flow[k]`` at one pixel."""
        if self._numpy:
            fx, fy = (float(v) for v in self._flow[k, row, col])
            if math.isfinite(fx) and math.isfinite(fy):
                return fx, fy
        fx, fy = self.at(k, np.array([col]), np.array([row]))  # raises if non-finite
        return float(fx[0]), float(fy[0])

    def many(self, k0: int, cols: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dx, dy)``, each ``[m, p]``: row ``i`` of ``flow[k0 + i]`` at pixels ``(cols[i],
        rows[i])``; a numpy array is read in one call."""
        if not self._numpy:
            pairs = [self.at(k0 + i, c, r) for i, (c, r) in enumerate(zip(cols, rows, strict=True))]
            if not pairs:
                return np.zeros(cols.shape), np.zeros(cols.shape)
            fx, fy = zip(*pairs, strict=True)
            return np.array(fx), np.array(fy)
        frames = np.arange(k0, k0 + len(cols))[:, None]
        if self._pixels is not None:
            index = (frames * self.height + rows) * self.width + cols
            values = self._pixels.reshape(-1, 2).take(index, axis=0).astype(np.float64)
        else:
            values = self._flow[frames, rows, cols].astype(np.float64)
        if not np.isfinite(values).all():
            i = int(np.flatnonzero(~np.isfinite(values).all(axis=(1, 2)))[0])
            self.at(k0 + i, cols[i], rows[i])  # raises, naming the frame
        return values[..., 0], values[..., 1]

    def _block(self, k: int, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        c0, c1, r0, r1 = int(cols.min()), int(cols.max()) + 1, int(rows.min()), int(rows.max()) + 1
        if self._rectangles is None:
            self._rectangles = _reads_rectangles(self._flow, k)
        if self._rectangles:
            block = np.asarray(self._flow[k, r0:r1, c0:c1])
            expected = (r1 - r0, c1 - c0, 2)
        else:
            if self._cached is None or self._cached[0] != k:
                self._cached = (k, np.asarray(self._flow[k]))
            block, expected = self._cached[1], self._frame_shape
            c0 = r0 = 0
        if block.shape != expected:
            raise ValueError(f"flow[{k}] gave an array of shape {block.shape}, not {expected}")
        return block[rows - r0, cols - c0].astype(np.float64)


def _reads_rectangles(flow: Any, k: int) -> bool:
    """Whether ``flow[k, r0:r1, c0:c1]`` gives a rectangle (tried on one pixel of frame ``k``)."""
    try:
        probe = np.asarray(flow[k, 0:1, 0:1])
    except (TypeError, IndexError, KeyError, ValueError, NotImplementedError):
        return False
    return probe.shape == (1, 1, 2)


def _guide(
    frames: _FlowFrames, start: Point, end: Point, width: int, height: int
) -> tuple[np.ndarray, float]:
    """``[n + 1, 2]`` pixels: ``start`` carried along the (nearest-pixel) flow, bent linearly
    so that it arrives at ``end``; and a rough estimate of the optimum: the squared rounding
    of each flow vector met, plus the drift spread evenly, ``||end - carried||^2 / n``. Only
    the search's budget depends on these, never the answer."""
    n = end[0] - start[0]
    pos = np.empty((n + 1, 2))
    x, y = pos[0] = start[1:]
    rounding = 0.0
    for i in range(n):
        col, row = min(max(round(x), 0), width - 1), min(max(round(y), 0), height - 1)
        fx, fy = frames.pixel(start[0] + i, col, row)
        rounding += (fx - round(fx)) ** 2 + (fy - round(fy)) ** 2
        x, y = pos[i + 1] = min(max(x + fx, 0), width - 1), min(max(y + fy, 0), height - 1)
    drift = np.array(end[1:]) - pos[n]
    pos += np.linspace(0.0, 1.0, n + 1)[:, None] * drift
    guide = np.clip(np.rint(pos), 0, [width - 1, height - 1]).astype(np.int64)
    return guide, rounding + float(drift @ drift) / n


class _Band:
    """A window of pixels around the guide at each frame but the first and last (``start``
    and ``end`` only there): ``2 BAND_RADIUS + 1`` wide and high where the grid allows, centred
    on the guide unless that would leave the grid. With the least cost from each of its pixels
    to ``end`` through the band, ``cost_to_go(k, cols, rows)``; its value at ``start``,
    ``cost``, is the cost of the best path within the band, ``path()``."""

    def __init__(
        self, frames: _FlowFrames, guide: np.ndarray, start: Point, width: int, height: int
    ) -> None:
        n = len(guide) - 1
        self._t0 = start[0]
        w, h = min(2 * BAND_RADIUS + 1, width), min(2 * BAND_RADIUS + 1, height)
        self._w = w
        self._c0 = np.clip(guide[:, 0] - BAND_RADIUS, 0, width - w)
        self._r0 = np.clip(guide[:, 1] - BAND_RADIUS, 0, height - h)
        ox, oy = np.arange(w), np.arange(h)
        cols = (
            (self._c0[1:n, None, None] + ox[None, None, :]).repeat(h, axis=1).reshape(n - 1, h * w)
        )
        rows = (
            (self._r0[1:n, None, None] + oy[None, :, None]).repeat(w, axis=2).reshape(n - 1, h * w)
        )
        fx, fy = frames.many(start[0] + 1, cols, rows)
        # per frame i: the window's pixels and where their flow leads (frame 0: start only)
        self._cols = [np.array([start[1]]), *cols]
        self._rows = [np.array([start[2]]), *rows]
        f0x, f0y = frames.pixel(*start)
        self._gx = [self._cols[0] + f0x, *(cols + fx)]
        self._gy = [self._rows[0] + f0y, *(rows + fy)]
        self._cols.append(guide[n:, 0])
        self._rows.append(guide[n:, 1])
        to_go = [np.zeros(1)]  # from the end backwards, reversed below
        for i in range(n - 1, -1, -1):
            if i == n - 1:  # to the end
                cost = np.square(guide[n, 0] - self._gx[i]) + np.square(guide[n, 1] - self._gy[i])
            else:  # to the window of frame i + 1
                c0, r0 = int(self._c0[i + 1]), int(self._r0[i + 1])
                cost = _window_step(self._gx[i], self._gy[i], c0, r0, w, h, to_go[-1])
            to_go.append(cost)
        to_go.reverse()
        self._to_go = to_go
        self.cost = float(to_go[0][0])

    def cost_to_go(self, k: int, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The band's least cost from pixels ``(cols, rows)`` of frame ``k`` (``start.t < k <
        end.t``) to ``end``; ``inf`` where a pixel is outside the band."""
        i = k - self._t0
        c, r = cols - self._c0[i], rows - self._r0[i]
        w, h = self._w, self._to_go[i].size // self._w
        inside = np.flatnonzero((c >= 0) & (c < w) & (r >= 0) & (r < h))
        out = np.full(cols.size, np.inf)
        out[inside] = self._to_go[i][r[inside] * w + c[inside]]
        return out

    def path(self) -> tuple[np.ndarray, float]:
        """The least-cost path within the band (from ``start`` forwards along the cost to go)."""
        n = len(self._gx)
        path = np.empty((n + 1, 2), dtype=np.int64)
        j, total = 0, 0.0
        for i in range(n):
            path[i] = self._cols[i][j], self._rows[i][j]
            step = np.square(self._cols[i + 1] - self._gx[i][j])
            step += np.square(self._rows[i + 1] - self._gy[i][j])
            j = int(np.argmin(step + self._to_go[i + 1]))
            total += float(step[j])
        path[n] = self._cols[n][0], self._rows[n][0]
        return path, total


def _forward(
    frames: _FlowFrames,
    start: Point,
    end: Point,
    tau: float,
    bound: float,
    band: _Band,
    deadline: float = math.inf,
) -> tuple[list[_Layer] | None, float, float]:
    """Kept states of frames ``start.t .. end.t - 1`` (``None`` if some frame keeps none),
    with the budget and the upper bound in force at the end: each frame's states that reach
    the band give a real path (the exact cost to them plus the band's cost to go), which may
    lower the bound, and the budget never exceeds the bound. Raises ``_PastDeadline`` once
    ``time.perf_counter()`` passes ``deadline`` with work left (it looks between frames and
    within long steps)."""
    width, height = frames.width, frames.height
    cols, rows = np.array([start[1]]), np.array([start[2]])
    cost = np.zeros(1)
    layers = []
    for k in range(start[0], end[0]):
        if cost.size == 0:
            return None, tau, bound
        if (k - start[0]) % _BAND_EVERY == 0 and k > start[0]:
            through_band = float((cost + band.cost_to_go(k, cols, rows)).min())
            bound = min(bound, through_band * (1 + _RELATIVE_SLACK))
        if bound + _RELATIVE_SLACK < tau:
            tau = bound + _RELATIVE_SLACK
            keep = cost <= tau
            cols, rows, cost = cols[keep], rows[keep], cost[keep]
        gx, gy = frames.targets(k, cols, rows)
        layer = _Layer(cols, rows, cost, gx, gy)
        layers.append(layer)
        if k + 1 < end[0]:
            _on_time(deadline)
            cols, rows, cost = _step(cost, layer.gx, layer.gy, tau, width, height, deadline)
    return layers, tau, bound


def _step(
    cost: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    tau: float,
    width: int,
    height: int,
    deadline: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels ``q`` of the next frame with ``min_p cost_p + ||q - g_p||^2 <= tau``, and that
    minimum. State ``p`` only reaches the pixels of its disc of radius ``sqrt(tau - cost_p)``
    around ``g_p``; the discs' bounding box in the grid and the pixels of the squares around
    them (an upper bound on the pushes) choose how the step is evaluated."""
    c0, c1, r0, r1, pushes = _reach(cost, gx, gy, tau, _MARGIN, width, height)
    if pushes == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), cost[:0]
    area = (c1 - c0 + 1) * (r1 - r0 + 1)
    if pushes > PUSH_LIMIT * area:
        return _nearest_step(cost, gx, gy, (c0, c1, r0, r1), tau, deadline)
    if area > SPARSE_LIMIT * pushes:
        return _sparse_pushes(cost, gx, gy, tau, _MARGIN, width, height, pushes)
    best = np.full((r1 - r0 + 1) * (c1 - c0 + 1), np.inf)
    for i in range(0, cost.size, _CHUNK):
        _on_time(deadline)
        chunk = slice(i, i + _CHUNK)
        _dense_pushes(cost[chunk], gx[chunk], gy[chunk], tau, _MARGIN, c0, c1, r0, r1, best)
    return _kept(best, tau, c0, r0, c1 - c0 + 1)


def _nearest_step(
    cost: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    rect: tuple[int, int, int, int],
    tau: float,
    deadline: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The min-plus step on the pixels of ``rect`` (inclusive ``c0, c1, r0, r1``) as an exact
    nearest-neighbour query; keeps the pixels whose value is at most ``tau``."""
    c0, c1, r0, r1 = rect
    rows, cols = (a.ravel() for a in np.mgrid[r0 : r1 + 1, c0 : c1 + 1])
    tree = cKDTree(np.column_stack([gx, gy, np.sqrt(cost)]))
    targets = np.column_stack([cols, rows, np.zeros(cols.size)])
    limit = math.sqrt(tau) * (1 + _RELATIVE_SLACK)
    distance = np.empty(cols.size)
    for i in range(0, cols.size, _QUERY_CHUNK):
        _on_time(deadline)
        chunk = slice(i, i + _QUERY_CHUNK)
        distance[chunk], _ = tree.query(targets[chunk], distance_upper_bound=limit)
    value = np.square(distance)
    keep = value <= tau
    return cols[keep], rows[keep], value[keep]


# The compiled kernels (numba, cached on disk next to this file: compiled once per machine).
# Each walks a state's disc row by row: the rows within ``radius + margin`` of ``g``, on each
# the columns within its half-chord ``+ margin``, so float rounding never leaves out a pixel
# whose value is within the budget (``margin`` px more may be pushed: values above the
# budget, dropped with the others).


@numba.njit(cache=True, nogil=True)
def _reach(
    cost: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    tau: float,
    margin: float,
    width: int,
    height: int,
) -> tuple[int, int, int, int, int]:
    """The bounding box ``c0, c1, r0, r1`` (inclusive) in the grid of the states' discs, and
    the pixels of the grid within the squares around them (0 when no disc meets the grid)."""
    c0, c1, r0, r1, pushes = width, -1, height, -1, 0
    for i in range(cost.size):
        rest = tau - cost[i]
        if rest < 0.0:
            continue
        radius = math.sqrt(rest) + margin
        lo_c = max(np.ceil(gx[i] - radius), 0.0)
        hi_c = min(np.floor(gx[i] + radius), width - 1.0)
        lo_r = max(np.ceil(gy[i] - radius), 0.0)
        hi_r = min(np.floor(gy[i] + radius), height - 1.0)
        if lo_c > hi_c or lo_r > hi_r:
            continue
        a, b, c, d = int(lo_c), int(hi_c), int(lo_r), int(hi_r)
        pushes += (b - a + 1) * (d - c + 1)
        c0, c1, r0, r1 = min(c0, a), max(c1, b), min(r0, c), max(r1, d)
    return c0, c1, r0, r1, pushes


@numba.njit(cache=True, nogil=True)
def _dense_pushes(
    cost: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    tau: float,
    margin: float,
    c0: int,
    c1: int,
    r0: int,
    r1: int,
    best: np.ndarray,
) -> None:
    """Lower ``best`` (the pixels of columns ``c0..c1`` and rows ``r0..r1``, row-major) to
    ``cost_p + ||q - g_p||^2`` at every pixel ``q`` of the square around each state's disc
    (the pixel columns and rows the disc spans: about 4/pi its pixels, but without a square
    root per row, 2x faster than walking the disc's rows)."""
    span = c1 - c0 + 1
    ex = np.empty(span)
    for i in range(cost.size):
        rest = tau - cost[i]
        if rest < 0.0:
            continue
        x, y = gx[i], gy[i]
        radius = math.sqrt(rest) + margin
        lo_r, hi_r = max(np.ceil(y - radius), float(r0)), min(np.floor(y + radius), float(r1))
        lo_c, hi_c = max(np.ceil(x - radius), float(c0)), min(np.floor(x + radius), float(c1))
        if lo_r > hi_r or lo_c > hi_c:  # (also before any conversion of a value off the grid)
            continue
        a, b = int(lo_c), int(hi_c) + 1
        for col in range(a, b):
            ex[col - a] = (col - x) * (col - x)
        for row in range(int(lo_r), int(hi_r) + 1):
            ey = cost[i] + (row - y) * (row - y)
            base = (row - r0) * span + a - c0
            for j in range(b - a):
                value = ey + ex[j]
                old = best[base + j]
                best[base + j] = value if value < old else old


@numba.njit(cache=True, nogil=True)
def _kept(
    best: np.ndarray, tau: float, c0: int, r0: int, span: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels of ``best`` (row-major, ``span`` columns from ``(c0, r0)``) at most ``tau``:
    columns, rows and values, in raster order."""
    n = 0
    for value in best:
        if value <= tau:
            n += 1
    cols, rows, cost = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    j = 0
    for row in range(best.size // span):
        base = row * span
        for col in range(span):
            if best[base + col] <= tau:
                cols[j], rows[j], cost[j] = c0 + col, r0 + row, best[base + col]
                j += 1
    return cols, rows, cost


@numba.njit(cache=True, nogil=True)
def _sparse_pushes(
    cost: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    tau: float,
    margin: float,
    width: int,
    height: int,
    pushes: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step for states scattered over an area much larger than their discs: every push
    within the grid listed (at most ``pushes``), sorted by pixel, reduced to each pixel's
    minimum; the pixels at most ``tau``, in raster order."""
    pixel, value = np.empty(pushes, np.int64), np.empty(pushes)
    n = 0
    for i in range(cost.size):
        rest = tau - cost[i]
        if rest < 0.0:
            continue
        x, y = gx[i], gy[i]
        radius = math.sqrt(rest) + margin
        lo_r = max(np.ceil(y - radius), 0.0)
        hi_r = min(np.floor(y + radius), height - 1.0)
        if lo_r > hi_r:
            continue
        for row in range(int(lo_r), int(hi_r) + 1):
            ey = cost[i] + (row - y) * (row - y)
            half = math.sqrt(max(tau - ey, 0.0)) + margin
            lo_c, hi_c = max(np.ceil(x - half), 0.0), min(np.floor(x + half), width - 1.0)
            if lo_c > hi_c:
                continue
            for col in range(int(lo_c), int(hi_c) + 1):
                v = ey + (col - x) * (col - x)
                if v <= tau:
                    pixel[n], value[n] = row * width + col, v
                    n += 1
    order = np.argsort(pixel[:n])
    cols, rows, out = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    m = -1
    for i in order:
        if m >= 0 and rows[m] * width + cols[m] == pixel[i]:
            out[m] = min(out[m], value[i])
        else:
            m += 1
            rows[m], cols[m] = pixel[i] // width, pixel[i] % width
            out[m] = value[i]
    return cols[: m + 1], rows[: m + 1], out[: m + 1]


@numba.njit(cache=True, nogil=True)
def _targets(
    pixels: np.ndarray, cols: np.ndarray, rows: np.ndarray, width: int
) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(col + dx, row + dy)`` for one frame's flow ``pixels`` (``[H * W, 2]``) at ``(cols,
    rows)``, as float64, and whether all the flow read is finite."""
    gx, gy = np.empty(cols.size), np.empty(cols.size)
    finite = True
    for i in range(cols.size):
        j = rows[i] * width + cols[i]
        fx, fy = np.float64(pixels[j, 0]), np.float64(pixels[j, 1])
        if not (math.isfinite(fx) and math.isfinite(fy)):
            finite = False
        gx[i], gy[i] = cols[i] + fx, rows[i] + fy
    return gx, gy, finite


@numba.njit(cache=True, nogil=True)
def _window_step(
    gx: np.ndarray, gy: np.ndarray, c0: int, r0: int, w: int, h: int, to_go: np.ndarray
) -> np.ndarray:
    """Per source ``g`` the least ``||q - g||^2 + to_go[q]`` over the ``w x h`` window of
    pixels from ``(c0, r0)`` (``to_go`` row-major over it); a row whose least ``to_go`` plus
    its distance from ``g`` cannot beat the best so far is skipped."""
    floor = np.empty(h)
    for a in range(h):
        floor[a] = to_go[a * w : (a + 1) * w].min()
    out = np.empty(gx.size)
    for i in range(gx.size):
        best = np.inf
        for a in range(h):
            ey = (r0 + a - gy[i]) * (r0 + a - gy[i])
            if ey + floor[a] >= best:
                continue
            for b in range(w):
                value = ey + (c0 + b - gx[i]) * (c0 + b - gx[i]) + to_go[a * w + b]
                best = min(best, value)
        out[i] = best
    return out


@numba.njit(cache=True, nogil=True)
def _predecessor(
    cost: np.ndarray, gx: np.ndarray, gy: np.ndarray, col: int, row: int
) -> tuple[int, float]:
    """The state with the least ``cost + ||(col, row) - g||^2`` (the first of equals) and its
    step's cost ``||(col, row) - g||^2``."""
    j, best, step = 0, np.inf, 0.0
    for i in range(cost.size):
        ex, ey = col - gx[i], row - gy[i]
        value = cost[i] + (ex * ex + ey * ey)
        if value < best:
            j, best, step = i, value, ex * ex + ey * ey
    return j, step


def _backtrack(layers: list[_Layer], end: Point) -> tuple[np.ndarray, float]:
    """Follow arg-min predecessors back from ``end``; return the path and its cost."""
    path = np.empty((len(layers) + 1, 2), dtype=np.int64)
    path[-1] = end[1:]
    total = 0.0
    for i in range(len(layers) - 1, -1, -1):
        layer = layers[i]
        j, step = _predecessor(layer.cost, layer.gx, layer.gy, path[i + 1, 0], path[i + 1, 1])
        total += step
        path[i] = layer.cols[j], layer.rows[j]
    return path, total
