"""Keyframes -> dense track: one position (or occlusion) per frame.

This is the single place that turns a validated keyframe list into per-frame points, so the
assist engine can grow here without its callers changing. Rules (DESIGN.md, "Track assist"):

- occluded before the first ``ENTER`` and from after an ``EXIT`` until the next ``ENTER``;
- between two keyframes of a segment fewer than :data:`MIN_FLOW_GAP` frames apart, or with
  ``interpolation="linear"`` (or ``"imported"``, a dataset's track, never re-interpolated),
  or without flow: the straight line;
- ``"paper"``: the paper's exact integer shortest path (``assist.shortest_path.solve``) on the
  forward flow from the clicked pixel ``(floor(x), floor(y))`` to the next one, output at
  pixel centres ``(col + 0.5, row + 0.5)``; keyframe frames keep their exact clicks;
- ``"assist"`` (default): the paper's path, then refined to sub-pixel positions by
  :func:`refine` (see there for what it minimises and ``docs/benchmarks.md`` for the
  simulated-annotator measurements that chose it);
- a flow gap whose exact search runs past :data:`MAX_SOLVE_SECONDS` (clicks far from where
  the flow leads) takes the best path near the flow instead (``SearchTooLarge``), and
  ``DenseTrack.note`` names the gap, so that no gap keeps a save waiting long;
- after the last keyframe of a segment without ``EXIT``: with flow, the point follows the
  forward flow to the end of the video (:func:`propagate`), occluded on frames where it lies
  outside the image; without flow it is held where it was clicked.

Without flow every mode falls back to linear and ``DenseTrack.note`` says so. A
:class:`GapCache` keeps solved gaps, so a save re-solves only the gaps whose keyframes changed.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np

from assist.keyframes import Keyframe, segments
from assist.shortest_path import SearchTooLarge, solve

# "imported": a track from a TAP-Vid dataset. Its keyframes sit on every visible frame, so
# they are its dense track; it is never re-interpolated from the flow (linear where edited).
Interpolation = Literal["assist", "paper", "linear", "imported"]
INTERPOLATIONS: tuple[Interpolation, ...] = ("assist", "paper", "linear")
MIN_FLOW_GAP = 5  # keyframes fewer frames apart than this are joined linearly (the paper's rule)
REFINE_MARGIN = 6  # px of flow read around the paper's path for the sub-pixel refinement
REFINE_ITERATIONS = 8
REFINE_DAMPING = 1e-3  # Levenberg-Marquardt term on the normal equations
MAX_SOLVE_SECONDS = 0.5
"""How long one gap's exact search may run before the gap takes the best path near the flow
(a search step already under way finishes first; see ``benchmarks/assist_speed.py``)."""


class VideoFlow(Protocol):
    """A video's flow: ``forward[i]`` maps frame ``i`` to ``i + 1``, ``backward[i]`` frame
    ``i + 1`` to ``i``; each ``[n_pairs, H, W, 2]`` with ``.shape`` and numpy basic indexing
    (``[i]`` and ``[i, r0:r1, c0:c1]``). ``assist.flow_store.FlowStore`` is one."""

    forward: Any
    backward: Any


@dataclass(frozen=True)
class ArrayFlow:
    """:class:`VideoFlow` over in-memory arrays (tests, benchmarks)."""

    forward: np.ndarray
    backward: np.ndarray


@dataclass(frozen=True)
class DenseTrack:
    """``points`` ``[T, 2]`` float64 as ``(x, y)`` (NaN where occluded), ``occluded`` ``[T]``.

    ``method`` says what produced the in-between frames; ``note`` explains a fallback (for
    example flow that is not computed yet) and is ``None`` when the requested method ran.
    """

    points: np.ndarray
    occluded: np.ndarray
    method: Interpolation
    note: str | None = None

    def points_json(self) -> list[list[float] | None]:
        """Per frame ``[x, y]``, or ``None`` where occluded; raises ``ValueError`` if a
        visible frame has no finite position (a bug upstream, never to be stored)."""
        visible = ~self.occluded
        if not np.isfinite(self.points[visible]).all():
            bad = np.flatnonzero(visible & ~np.isfinite(self.points).all(axis=1))
            raise ValueError(f"visible frames without a finite position: {bad[:10].tolist()}")
        return [
            None if occ else [float(p[0]), float(p[1])]
            for p, occ in zip(self.points, self.occluded, strict=True)
        ]


class GapCache:
    """Gaps already interpolated, keyed by the flow they were solved on and their two
    keyframes; least recently used ones are dropped beyond ``max_gaps``. Thread-safe."""

    def __init__(self, max_gaps: int = 4096) -> None:
        self.max_gaps = max_gaps
        self._gaps: OrderedDict[Hashable, tuple[np.ndarray, str | None]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> tuple[np.ndarray, str | None] | None:
        with self._lock:
            found = self._gaps.get(key)
            if found is not None:
                self._gaps.move_to_end(key)
            return found

    def put(self, key: Hashable, gap: tuple[np.ndarray, str | None]) -> None:
        with self._lock:
            self._gaps[key] = gap
            self._gaps.move_to_end(key)
            while len(self._gaps) > self.max_gaps:
                self._gaps.popitem(last=False)


def dense_track(
    keyframes: list[Keyframe],
    n_frames: int,
    interpolation: Interpolation = "assist",
    flow: VideoFlow | None = None,
    *,
    cache: GapCache | None = None,
    flow_key: Hashable = None,
) -> DenseTrack:
    """Dense points for ``keyframes`` (already checked by ``parse_keyframes``) over ``n_frames``.

    ``flow`` is the video's flow (``n_frames - 1`` pairs), or ``None`` when it is not ready:
    then every mode interpolates linearly and a non-linear request says so in ``note``.
    With a ``cache`` and a ``flow_key`` that names this flow, solved gaps are reused (only
    exact ones: a gap cut off at :data:`MAX_SOLVE_SECONDS` is solved again next time).
    """
    points = np.full((n_frames, 2), np.nan)
    occluded = np.ones(n_frames, dtype=bool)
    use_flow = flow is not None and interpolation in ("assist", "paper")
    method: Interpolation = interpolation if use_flow else "linear"
    notes = []
    for segment in segments(keyframes):
        kfs = segment.keyframes
        for a, b in zip(kfs[:-1], kfs[1:], strict=True):
            key = (flow_key, method, a.t, a.x, a.y, b.t, b.x, b.y)
            gap = cache.get(key) if cache is not None and flow_key is not None else None
            if gap is None:
                gap = interpolate_gap(a, b, method, flow, MAX_SOLVE_SECONDS)
                if cache is not None and flow_key is not None and gap[1] is None:
                    cache.put(key, gap)  # a cut-off gap is solved again next time
            points[a.t : b.t + 1] = gap[0]
            if gap[1] is not None:
                notes.append(gap[1])
        last = kfs[-1]
        points[last.t] = (last.x, last.y)  # also a segment of one keyframe, an open ENTER
        occluded[segment.start : last.t + 1] = False
        if segment.closed or last.t == n_frames - 1:
            continue
        if use_flow:
            assert flow is not None
            ahead = propagate(flow.forward, (last.x, last.y), last.t, n_frames - 1)
            inside = _inside(ahead, flow.forward.shape[2], flow.forward.shape[1])
            points[last.t + 1 :] = np.where(inside[1:, None], ahead[1:], np.nan)
            occluded[last.t + 1 :] = ~inside[1:]
        else:
            points[last.t + 1 :] = (last.x, last.y)
            occluded[last.t + 1 :] = False
    if interpolation not in ("linear", "imported") and not use_flow:
        notes.append(
            f"{interpolation} needs optical flow, which is not available: interpolated linearly"
        )
    note = "; ".join(notes) if notes else None
    return DenseTrack(points=points, occluded=occluded, method=method, note=note)


def interpolate_gap(
    a: Keyframe,
    b: Keyframe,
    method: Interpolation,
    flow: VideoFlow | None = None,
    max_seconds: float | None = MAX_SOLVE_SECONDS,
) -> tuple[np.ndarray, str | None]:
    """Points ``[b.t - a.t + 1, 2]`` for frames ``a.t .. b.t`` between two keyframes of a
    segment, by ``method`` (flow methods need ``flow``; gaps under :data:`MIN_FLOW_GAP` frames
    are linear whatever the method). The first and last rows are the clicks themselves.
    Also returns a note when the exact search was cut off at ``max_seconds`` (else ``None``)."""
    if method in ("linear", "imported") or b.t - a.t < MIN_FLOW_GAP:
        return _linear(a, b), None
    if flow is None:
        raise ValueError(f"{method!r} interpolation needs flow")
    width, height = flow.forward.shape[2], flow.forward.shape[1]
    start, end = _pixel(a, width, height), _pixel(b, width, height)
    note = None
    try:
        path, _ = solve(flow.forward, start, end, max_seconds=max_seconds)
    except SearchTooLarge as cut:
        path = cut.path
        note = (
            f"frames {a.t}-{b.t}: the clicks are far from where the flow leads, so the exact "
            f"path search was cut off; the path follows the flow near its guide instead"
        )
    out = path + 0.5
    out[0], out[-1] = (a.x, a.y), (b.x, b.y)
    if method == "paper":
        return out, note
    return refine(flow, out, a.t), note


def _pixel(kf: Keyframe, width: int, height: int) -> tuple[int, int, int]:
    """``(t, col, row)`` of the pixel a click lies in, clamped into the image."""
    col = min(max(math.floor(kf.x), 0), width - 1)
    row = min(max(math.floor(kf.y), 0), height - 1)
    return kf.t, col, row


def _linear(a: Keyframe, b: Keyframe) -> np.ndarray:
    """Frames ``a.t .. b.t`` on the straight line between two keyframes."""
    n = b.t - a.t
    if n == 0:
        return np.array([[a.x, a.y]])
    w = np.arange(n + 1)[:, None] / n
    return (1 - w) * np.array([a.x, a.y]) + w * np.array([b.x, b.y])


def _inside(xy: np.ndarray, width: int, height: int) -> np.ndarray:
    return (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)


def _bilinear(
    fields: np.ndarray, xy: np.ndarray, r0: int = 0, c0: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Flow of ``fields[k]`` (``[K, h, w, 2]``: rows ``r0..``, columns ``c0..`` of K frames)
    at image point ``xy[k]`` (``[K, 2]``), bilinear between pixel centres and nearest-pixel
    beyond the field's edge; returns values ``[K, 2]`` and their derivatives
    ``d flow / d (x, y)`` ``[K, 2, 2]`` (zero across a clamped edge)."""
    h, w = fields.shape[1:3]
    k = np.arange(len(fields))
    u_raw, v_raw = xy[:, 0] - 0.5 - c0, xy[:, 1] - 0.5 - r0
    u, v = np.clip(u_raw, 0, w - 1), np.clip(v_raw, 0, h - 1)
    j0 = np.minimum(np.floor(u).astype(np.intp), max(w - 2, 0))
    i0 = np.minimum(np.floor(v).astype(np.intp), max(h - 2, 0))
    j1, i1 = np.minimum(j0 + 1, w - 1), np.minimum(i0 + 1, h - 1)
    fu, fv = (u - j0)[:, None], (v - i0)[:, None]
    f00, f01 = fields[k, i0, j0], fields[k, i0, j1]
    f10, f11 = fields[k, i1, j0], fields[k, i1, j1]
    value = (1 - fv) * ((1 - fu) * f00 + fu * f01) + fv * ((1 - fu) * f10 + fu * f11)
    du = (1 - fv) * (f01 - f00) + fv * (f11 - f10)
    dv = (1 - fu) * (f10 - f00) + fu * (f11 - f01)
    du[(u_raw < 0) | (u_raw > w - 1)] = 0.0
    dv[(v_raw < 0) | (v_raw > h - 1)] = 0.0
    return value, np.stack([du, dv], axis=-1)


def propagate(forward: Any, start: tuple[float, float], t0: int, t1: int) -> np.ndarray:
    """Positions ``[t1 - t0 + 1, 2]`` of the point ``start`` of frame ``t0`` carried along the
    forward flow to frame ``t1``: bilinear flow at the current sub-pixel position,
    nearest-pixel flow outside the image (the paper's RAFT baseline). Reads a 2x2 window of
    each frame's flow."""
    height, width = forward.shape[1], forward.shape[2]
    out = np.empty((t1 - t0 + 1, 2))
    out[0] = start
    for k, t in enumerate(range(t0, t1)):
        x, y = out[k]
        c0 = min(max(math.floor(x - 0.5), 0), max(width - 2, 0))
        r0 = min(max(math.floor(y - 0.5), 0), max(height - 2, 0))
        window = np.asarray(forward[t, r0 : r0 + 2, c0 : c0 + 2], dtype=np.float64)
        step, _ = _bilinear(window[None], out[k : k + 1], r0, c0)
        out[k + 1] = out[k] + step[0]
    return out


def refine(flow: VideoFlow, guide: np.ndarray, t0: int) -> np.ndarray:
    """Sub-pixel positions for frames ``t0 .. t0 + len(guide) - 1`` near ``guide`` ``[n, 2]``
    (whose first and last rows are the clicks, kept exactly).

    Minimises, over continuous positions ``x``, the paper's objective in both directions,
    ``sum_i ||x_{i+1} - x_i - F_i(x_i)||^2 + ||x_i - x_{i+1} - B_i(x_{i+1})||^2`` with ``F``
    and ``B`` the forward and backward flow sampled bilinearly, by damped Gauss-Newton
    started from ``guide`` (the integer optimum, which has already chosen the basin).
    """
    n = len(guide)
    if n < 3:
        return guide.copy()
    height, width = flow.forward.shape[1], flow.forward.shape[2]
    lo = np.floor(guide.min(axis=0) - 0.5).astype(int) - REFINE_MARGIN
    hi = np.ceil(guide.max(axis=0) - 0.5).astype(int) + REFINE_MARGIN + 1
    c0, r0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    c1, r1 = min(int(hi[0]), width), min(int(hi[1]), height)
    frames = range(t0, t0 + n - 1)
    fwd = np.stack([np.asarray(flow.forward[t, r0:r1, c0:c1], np.float64) for t in frames])
    bwd = np.stack([np.asarray(flow.backward[t, r0:r1, c0:c1], np.float64) for t in frames])
    x = guide.astype(np.float64).copy()
    box_lo, box_hi = np.array([c0, r0], np.float64), np.array([c1, r1], np.float64)
    steps = np.arange(n - 1)
    eye = np.eye(2)
    for _ in range(REFINE_ITERATIONS):
        f, df = _bilinear(fwd, x[:-1], r0, c0)
        g, dg = _bilinear(bwd, x[1:], r0, c0)
        # residuals: forward r_i = x_{i+1} - x_i - F_i(x_i), backward q_i = x_i - x_{i+1} -
        # B_i(x_{i+1}); jac[residual i, its 2 components, frame k, x or y]
        res = np.concatenate([x[1:] - x[:-1] - f, x[:-1] - x[1:] - g])
        jac = np.zeros((2 * (n - 1), 2, n, 2))
        jac[steps, :, steps + 1] = eye
        jac[steps, :, steps] = -(eye + df)
        jac[n - 1 + steps, :, steps] = eye
        jac[n - 1 + steps, :, steps + 1] = -(eye + dg)
        j = jac[:, :, 1 : n - 1, :].reshape(4 * (n - 1), 2 * (n - 2))
        normal = j.T @ j
        normal[np.diag_indices_from(normal)] += REFINE_DAMPING
        delta = np.linalg.solve(normal, -(j.T @ res.reshape(-1))).reshape(n - 2, 2)
        x[1 : n - 1] = np.clip(x[1 : n - 1] + delta, box_lo, box_hi)
        if np.abs(delta).max() < 1e-3:
            break
    return x
