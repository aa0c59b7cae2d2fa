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
  ``DenseTrack.note`` names the gap, so that no gap keeps a save waiting long; with a
  :class:`GapCache` that answer is kept and the exact search goes on in the background
  (:data:`FINISH_SECONDS`), so the next save of the same keyframes is both quick and exact;
- after the last keyframe of a segment without ``EXIT``: with flow, the point follows the
  forward flow to the end of the video (:func:`propagate`, stepping over occluders along the
  flow's skips where the video has them), occluded on frames where it lies outside the
  image; without flow it is held where it was clicked;
- :class:`Limits` bound the work of one call whatever the keyframes: a flow gap longer than
  ``max_gap`` frames is a straight line, the propagation stops after ``max_propagate``
  frames (the point then stays where it got to), and gaps still unsolved after ``seconds``
  are straight lines until a later call; ``note`` says where each happened.

Without flow every mode falls back to linear and ``DenseTrack.note`` says so. A
:class:`GapCache` keeps solved gaps and propagations, so a save re-solves only the gaps whose
keyframes changed, and finishes the searches a save had to cut short.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.linalg import solveh_banded

from assist.keyframes import Keyframe, segments
from assist.shortest_path import SearchTooLarge, solve
from opticalflow.chains import chain_flow
from opticalflow.fields import VideoFlow, flow_at

# "imported": a track from a TAP-Vid dataset. Its keyframes sit on every visible frame, so
# they are its dense track; it is never re-interpolated from the flow (linear where edited).
Interpolation = Literal["assist", "paper", "linear", "imported"]
INTERPOLATIONS: tuple[Interpolation, ...] = ("assist", "paper", "linear")
MIN_FLOW_GAP = 5  # keyframes fewer frames apart than this are joined linearly (the paper's rule)
REFINE_MARGIN = 6  # px of flow read around the paper's path for the sub-pixel refinement
REFINE_ITERATIONS = 8
REFINE_DAMPING = 1e-3  # Levenberg-Marquardt term on the normal equations
FB_SIGMA = 0.5
"""px: forward-backward flow error at which a frame pair's flow counts half in :func:`refine`
(weight ``1 / (1 + (e / FB_SIGMA)^2)``). Consistent DIS flow returns within a few tenths of a
pixel; at occlusion boundaries and on surfaces it cannot follow the error is pixels
(``assist.hints.OCCLUSION_PX`` = 3 counts as hidden), so there the weight falls under 3 %.
Chosen on ``simulated_annotator.py --scenes hard --seed 100`` (0.5: 147 clicks, 1.0 not
run there, 2.0: 154, unweighted 155), confirmed on the evaluation seeds (docs/benchmarks.md)."""
MAX_SOLVE_SECONDS = 0.5
"""How long one gap's exact search may run before the gap takes the best path near the flow
(a search step already under way finishes first; see ``benchmarks/assist_speed.py``)."""
FINISH_SECONDS = 30.0
"""How long the background search of a gap a save cut short may run (:class:`GapCache`)."""
BACKGROUND_NICE = 10
"""The background search's thread runs this much nicer than the thread that started it
(where the OS allows), so that the saves it follows up take the CPU first."""
SKIP_CHAIN_FRAMES = 200
"""How far past its last keyframe a point is chained with the flow's skips (:func:`propagate`;
about 40 ms on cached flow, 0.2 ms a frame); further on it follows the forward flow alone. A
bound in frames, not time, so that what a save answers does not depend on the machine's
load; 200 frames is further than annotators look before their next click (one every 17-29
frames in ``benchmarks/simulated_annotator.py``), and keeps an open track's save on a long
video within the 250 ms of issue #16 (``benchmarks/save_latency.py``)."""
MAX_PENDING = 256
"""Gaps waiting for their background search in one :class:`GapCache`; beyond that a cut gap
is not kept, and the next save searches it again within :data:`MAX_SOLVE_SECONDS`."""

log = logging.getLogger(__name__)
Gap = tuple[np.ndarray, "str | None"]


@dataclass(frozen=True)
class Limits:
    """Bounds on the work of one :func:`dense_track` call, so that no keyframe list can
    make a save take unbounded time (memory grows linearly with the frames solved).

    ``max_gap``: a flow gap longer than this many frames is a straight line. ``max_propagate``:
    after an open segment's last keyframe the point follows the flow for at most this many
    frames, then stays where it got to. ``seconds``: once a call has run this long, its
    remaining gaps that are not cached are straight lines (solved on a later call)."""

    max_gap: int = 600
    max_propagate: int = 600
    seconds: float = 5.0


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
    keyframes; least recently used ones are dropped beyond ``max_gaps``. Thread-safe.

    A gap a save had to cut short (:func:`dense_track`) is kept as it was answered while
    one background thread searches it again for up to :data:`FINISH_SECONDS` and then
    replaces it, so a later save of the same keyframes gets the exact path at once. At most
    ``max_pending`` gaps wait for that (``0``: no background search, cut gaps not kept)."""

    def __init__(self, max_gaps: int = 4096, max_pending: int = MAX_PENDING) -> None:
        self.max_gaps = max_gaps
        self.max_pending = max_pending
        self._gaps: OrderedDict[Hashable, Gap] = OrderedDict()
        self._lock = threading.Lock()
        self._jobs: queue.SimpleQueue[tuple[Hashable, Callable[[], Gap]]] = queue.SimpleQueue()
        self._pending: set[Hashable] = set()
        self._worker: threading.Thread | None = None

    def get(self, key: Hashable) -> Gap | None:
        with self._lock:
            found = self._gaps.get(key)
            if found is not None:
                self._gaps.move_to_end(key)
            return found

    def put(self, key: Hashable, gap: Gap) -> None:
        with self._lock:
            self._keep(key, gap)

    def finish_later(self, key: Hashable, gap: Gap, search: Callable[[], Gap]) -> bool:
        """Keep ``gap`` (a cut-short answer) under ``key`` and run ``search`` in the
        background to replace it; ``False`` (nothing kept) when ``max_pending`` gaps are
        already waiting."""
        with self._lock:
            if key in self._pending:
                return True
            if len(self._pending) >= self.max_pending:
                return False
            self._pending.add(key)
            self._keep(key, gap)
            self._jobs.put((key, search))
            if self._worker is None or not self._worker.is_alive():
                self._worker = threading.Thread(target=self._finish, name="gap-search", daemon=True)
                self._worker.start()
        return True

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no background search is pending or running; ``False`` on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            with self._lock:
                if not self._pending:
                    return True
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.01)

    def _finish(self) -> None:
        with contextlib.suppress(OSError, AttributeError):  # Linux: the thread's own nice value
            me = threading.get_native_id()
            nice = os.getpriority(os.PRIO_PROCESS, me)
            os.setpriority(os.PRIO_PROCESS, me, min(19, nice + BACKGROUND_NICE))
        while True:
            key, search = self._jobs.get()
            try:
                found = search()
                with self._lock:
                    self._keep(key, found)
            except Exception:  # the flow went away, say: the kept answer stays
                log.exception("background search of gap %r failed", key)
            finally:
                with self._lock:
                    self._pending.discard(key)

    def _keep(self, key: Hashable, gap: Gap) -> None:  # with the lock held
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
    limits: Limits = Limits(),
) -> DenseTrack:
    """Dense points for ``keyframes`` (already checked by ``parse_keyframes``) over ``n_frames``.

    ``flow`` is the video's flow (``n_frames - 1`` pairs), or ``None`` when it is not ready:
    then every mode interpolates linearly and a non-linear request says so in ``note``.
    With a ``cache`` and a ``flow_key`` that names this flow, solved gaps are reused, and
    so are propagations; a flow gap cut short (at :data:`MAX_SOLVE_SECONDS`, or a straight
    line once ``limits.seconds`` have passed) is kept too, while the cache searches it again
    in the background (:meth:`GapCache.finish_later`). ``limits`` bound the work
    (:class:`Limits`); ``note`` says where they changed the track.
    """
    points = np.full((n_frames, 2), np.nan)
    occluded = np.ones(n_frames, dtype=bool)
    use_flow = flow is not None and interpolation in ("assist", "paper")
    method: Interpolation = interpolation if use_flow else "linear"
    store = cache if flow_key is not None else None  # results are kept only for named flow
    deadline = time.perf_counter() + limits.seconds
    notes = []
    for segment in segments(keyframes):
        kfs = segment.keyframes
        for a, b in zip(kfs[:-1], kfs[1:], strict=True):
            key = (flow_key, method, a.t, a.x, a.y, b.t, b.x, b.y)
            gap = store.get(key) if store is not None else None
            if gap is None:
                gap, short = _bounded_gap(a, b, method, flow, limits, deadline)
                if store is not None and not short:
                    store.put(key, gap)
                elif store is not None:
                    kept = (gap[0], f"{gap[1]} (the full search goes on; a later save uses it)")
                    if store.finish_later(key, kept, _search(a, b, method, flow)):
                        gap = kept
            points[a.t : b.t + 1] = gap[0]
            if gap[1] is not None:
                notes.append(gap[1])
        last = kfs[-1]
        points[last.t] = (last.x, last.y)  # also a segment of one keyframe, an open ENTER
        occluded[segment.start : last.t + 1] = False
        if segment.closed or last.t == n_frames - 1:
            continue
        if not use_flow:
            points[last.t + 1 :] = (last.x, last.y)
            occluded[last.t + 1 :] = False
            continue
        assert flow is not None
        end = min(n_frames - 1, last.t + limits.max_propagate)
        key = (flow_key, "propagate", last.t, last.x, last.y, end)
        ahead = store.get(key) if store is not None else None
        if ahead is None:
            ahead = (propagate(flow, (last.x, last.y), last.t, end), None)
            if store is not None:
                store.put(key, ahead)
        path = np.concatenate([ahead[0], np.repeat(ahead[0][-1:], n_frames - 1 - end, axis=0)])
        inside = _inside(path, flow.forward.shape[2], flow.forward.shape[1])
        points[last.t + 1 :] = np.where(inside[1:, None], path[1:], np.nan)
        occluded[last.t + 1 :] = ~inside[1:]
        if end < n_frames - 1:
            notes.append(
                f"after frame {end} the point stays where it was at frame {end}: the track "
                f"follows the motion for {limits.max_propagate} frames after its last "
                "keyframe; add a keyframe (or an EXIT) further on"
            )
    if interpolation not in ("linear", "imported") and not use_flow:
        notes.append(
            f"{interpolation} needs optical flow, which is not available: interpolated linearly"
        )
    note = "; ".join(notes) if notes else None
    return DenseTrack(points=points, occluded=occluded, method=method, note=note)


def _bounded_gap(
    a: Keyframe,
    b: Keyframe,
    method: Interpolation,
    flow: VideoFlow | None,
    limits: Limits,
    deadline: float,
) -> tuple[Gap, bool]:
    """:func:`interpolate_gap` within ``limits``: a straight line, with a note saying why,
    for a flow gap longer than ``limits.max_gap`` or once ``deadline`` has passed. Also says
    whether the gap was cut short for time (a longer search may do better)."""
    flow_gap = method in ("assist", "paper") and b.t - a.t >= MIN_FLOW_GAP
    if flow_gap and b.t - a.t > limits.max_gap:
        return (_linear(a, b), (
            f"frames {a.t}-{b.t}: the keyframes are more than {limits.max_gap} frames apart, "
            "so the track between them is a straight line; add a keyframe in between to "
            "follow the motion"
        )), False  # fmt: skip
    left = deadline - time.perf_counter()
    if flow_gap and left <= 0:
        return (_linear(a, b), (
            f"frames {a.t}-{b.t}: a straight line for now, since this save had already "
            f"taken {limits.seconds:g} s; save again to follow the motion here"
        )), True  # fmt: skip
    gap = interpolate_gap(a, b, method, flow, min(MAX_SOLVE_SECONDS, max(left, 0.0)))
    return gap, gap[1] is not None


def _search(
    a: Keyframe, b: Keyframe, method: Interpolation, flow: VideoFlow | None
) -> Callable[[], Gap]:
    """The background search of a gap cut short: :data:`FINISH_SECONDS` instead of
    :data:`MAX_SOLVE_SECONDS`."""
    return lambda: interpolate_gap(a, b, method, flow, FINISH_SECONDS)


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
            f"frames {a.t}-{b.t}: the clicks are far from where the motion leads, so the "
            "search for the best path was cut off to answer quickly; the track there follows "
            "the motion as well as it could in that time (add a keyframe where it drifts)"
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
    fields: np.ndarray, xy: np.ndarray, r0: Any = 0, c0: Any = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Flow of ``fields[k]`` (``[K, h, w, 2]``: rows ``r0..``, columns ``c0..`` of K frames,
    the offsets one for all or ``[K]``)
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


def propagate(flow: VideoFlow, start: tuple[float, float], t0: int, t1: int) -> np.ndarray:
    """Positions ``[t1 - t0 + 1, 2]`` of the point ``start`` of frame ``t0`` carried along the
    flow to frame ``t1``.

    Bilinear flow at the current sub-pixel position, nearest-pixel flow outside the image
    (the paper's RAFT baseline). For :data:`SKIP_CHAIN_FRAMES` frames each step is taken from
    the frame before or, where the flow has them, from a skip further back whose chain agrees
    better with the backward flow (:func:`opticalflow.chains.chain_flow`): a skip steps over
    an occluder that would drag a frame-by-frame chain away with it. That reads about four
    times the flow of a plain step, so further on the point follows the forward flow alone.
    """
    near = min(t1, t0 + SKIP_CHAIN_FRAMES)
    query = np.array([[t0, *start]], np.float64)
    chained = chain_flow(flow.forward, flow.backward, query, skips=flow.skips, span=(t0, near))
    path = np.empty((t1 - t0 + 1, 2))
    path[: near - t0 + 1] = chained.points[0, t0 : near + 1]
    x, y = float(path[near - t0, 0]), float(path[near - t0, 1])
    for t in range(near, t1):
        dx, dy = flow_at(flow.forward, t, x, y)
        x, y = x + dx, y + dy
        path[t + 1 - t0] = x, y
    return path


def refine(flow: VideoFlow, guide: np.ndarray, t0: int) -> np.ndarray:
    """Sub-pixel positions for frames ``t0 .. t0 + len(guide) - 1`` near ``guide`` ``[n, 2]``
    (whose first and last rows are the clicks, kept exactly).

    Minimises, over continuous positions ``x``, the paper's objective in both directions,
    ``sum_i ||x_{i+1} - x_i - F_i(x_i)||^2 + ||x_i - x_{i+1} - B_i(x_{i+1})||^2`` with ``F``
    and ``B`` the forward and backward flow sampled bilinearly, by damped Gauss-Newton
    started from ``guide`` (the integer optimum, which has already chosen the basin), each
    pair's two terms weighted by how well its flow agrees with itself forward and backward
    (:data:`FB_SIGMA`; reweighted every step), so the drift between the clicks is taken up
    where the flow is least sure (occlusion boundaries) instead of spread evenly. Each
    ``x_i`` stays within :data:`REFINE_MARGIN` pixels of ``guide[i]``, the window of flow read
    for it, so memory and time grow linearly with the gap: each residual joins two
    neighbouring frames, so the normal equations are block tridiagonal and solved banded.
    """
    n = len(guide)
    if n < 3:
        return guide.copy()
    height, width = flow.forward.shape[1], flow.forward.shape[2]
    size_c, size_r = min(2 * REFINE_MARGIN + 2, width), min(2 * REFINE_MARGIN + 2, height)
    c0 = np.clip(np.floor(guide[:, 0] - 0.5).astype(int) - REFINE_MARGIN, 0, width - size_c)
    r0 = np.clip(np.floor(guide[:, 1] - 0.5).astype(int) - REFINE_MARGIN, 0, height - size_r)
    lo = np.column_stack([c0, r0]).astype(np.float64)
    hi = lo + [size_c, size_r]

    def windows(direction: Any, at: slice) -> np.ndarray:
        """Pair ``i``'s flow around ``guide[i]`` (forward) or ``guide[i + 1]`` (backward)."""
        return np.stack(
            [
                np.asarray(direction[t0 + i, r : r + size_r, c : c + size_c], np.float64)
                for i, (c, r) in enumerate(zip(c0[at], r0[at], strict=True))
            ]
        )

    fwd, bwd = windows(flow.forward, slice(0, n - 1)), windows(flow.backward, slice(1, n))
    x = guide.astype(np.float64).copy()
    eye = np.eye(2)
    for _ in range(REFINE_ITERATIONS):
        f, df = _bilinear(fwd, x[:-1], r0[:-1], c0[:-1])
        g, dg = _bilinear(bwd, x[1:], r0[1:], c0[1:])
        # Residual pair i: forward r_i = x_{i+1} - x_i - F_i(x_i) (d/dx_i = -(I + dF_i),
        # d/dx_{i+1} = I) and backward q_i = x_i - x_{i+1} - B_i(x_{i+1}) (d/dx_i = I,
        # d/dx_{i+1} = -(I + dB_i)). Blocks of the normal matrix and the gradient by frame:
        r, q = x[1:] - x[:-1] - f, x[:-1] - x[1:] - g
        a, b = -(eye + df), -(eye + dg)
        # Both residuals of pair i count w_i (:func:`_fb_weights`, held fixed within a step).
        w = _fb_weights(f, x, bwd, r0, c0)
        w1, w3 = w[:, None], w[:, None, None]
        diag = np.zeros((n, 2, 2))
        diag[:-1] += w3 * (np.einsum("kci,kcj->kij", a, a) + eye)
        diag[1:] += w3 * (eye + np.einsum("kci,kcj->kij", b, b))
        off = w3 * (np.swapaxes(a, 1, 2) + b)  # block (i, i + 1): a_i^T I + I^T b_i
        grad = np.zeros((n, 2))
        grad[:-1] += w1 * (np.einsum("kci,kc->ki", a, r) + q)
        grad[1:] += w1 * (r + np.einsum("kci,kc->ki", b, q))
        delta = _solve_block_tridiagonal(diag[1:-1], off[1:-1], -grad[1:-1])
        x[1 : n - 1] = np.clip(x[1 : n - 1] + delta, lo[1:-1], hi[1:-1])
        if np.abs(delta).max() < 1e-3:
            break
    return x


def _fb_weights(f: np.ndarray, x: np.ndarray, bwd: np.ndarray, r0: Any, c0: Any) -> np.ndarray:
    """Per pair ``i`` the confidence ``1 / (1 + (e_i / FB_SIGMA)^2)`` of its flow, from the
    forward-backward error ``e_i = |F_i(x_i) + B_i(x_i + F_i(x_i))|`` at the current
    positions (``f`` is ``F_i(x_i)``; ``bwd`` the backward windows around ``guide[i + 1]``)."""
    back, _ = _bilinear(bwd, x[:-1] + f, r0[1:], c0[1:])
    error = np.hypot(*(f + back).T)
    return 1.0 / (1.0 + (error / FB_SIGMA) ** 2)


def _solve_block_tridiagonal(diag: np.ndarray, off: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the symmetric system with 2x2 blocks ``diag`` ``[m, 2, 2]`` on the diagonal and
    ``off`` ``[m - 1, 2, 2]`` above it (block ``(k, k + 1)``), damped by ``REFINE_DAMPING``,
    for ``rhs`` ``[m, 2]``; as a band of 3 diagonals above the main one."""
    m = len(diag)
    band = np.zeros((4, 2 * m))  # band[3 + i - j, j] = A[i, j]
    band[3, 0::2], band[3, 1::2] = diag[:, 0, 0], diag[:, 1, 1]
    band[3] += REFINE_DAMPING
    band[2, 1::2] = diag[:, 0, 1]
    band[2, 2::2] = off[:, 1, 0]
    band[1, 2::2], band[1, 3::2] = off[:, 0, 0], off[:, 1, 1]
    band[0, 3::2] = off[:, 0, 1]
    return solveh_banded(band, rhs.reshape(-1)).reshape(m, 2)
