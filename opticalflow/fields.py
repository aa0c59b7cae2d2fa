"""What every consumer of a video's flow reads it through: the ``VideoFlow`` protocol (the
stored ``opticalflow.store.FlowStore`` is one, ``ArrayFlow`` holds arrays in memory) and
bilinear sampling between pixel centres, written once for the track assist, its hints and
the model's flow stage.

A field is ``[n_pairs, H, W, 2]`` float ``(dx, dy)``: where the centre of pixel
``(col, row)``, the point ``(col + 0.5, row + 0.5)``, moves to in the next frame (or the
previous one, for backward flow). Outside the image a field takes its nearest pixel's value.
Both samplers read only the window of the field the points need, so a stored field decodes
only those blocks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

Skips = Mapping[int, tuple[Any, Any]]
"""Flow between frames ``k`` apart: ``k -> (forward_k, backward_k)``, both ``[T-k, H, W, 2]``,
``forward_k[i]`` from frame ``i`` to ``i + k`` and ``backward_k[i]`` from ``i + k`` to ``i``."""


class VideoFlow(Protocol):
    """A video's flow: ``forward[i]`` maps frame ``i`` to ``i + 1``, ``backward[i]`` frame
    ``i + 1`` to ``i``; each ``[n_pairs, H, W, 2]`` with ``.shape`` and numpy basic indexing
    (``[i]`` and ``[i, r0:r1, c0:c1]``); ``skips`` (:data:`Skips`, perhaps empty) the flow
    between frames further apart, indexed the same way. ``opticalflow.store.FlowStore`` is
    one."""

    forward: Any
    backward: Any
    skips: Skips


@dataclass(frozen=True)
class ArrayFlow:
    """:class:`VideoFlow` over in-memory arrays (tests, benchmarks, training clips)."""

    forward: np.ndarray
    backward: np.ndarray
    skips: Skips = field(default_factory=dict)


def flow_at(field: Any, t: int, x: float, y: float) -> tuple[float, float]:
    """``field[t]`` at the image point ``(x, y)``: reads a 2x2 window and interpolates in
    plain floats (one point at a time is most of a propagation's work over hundreds of
    frames, where numpy's per-call cost would dominate)."""
    height, width = field.shape[1], field.shape[2]
    c0 = min(max(math.floor(x - 0.5), 0), max(width - 2, 0))
    r0 = min(max(math.floor(y - 0.5), 0), max(height - 2, 0))
    window = np.asarray(field[t, r0 : r0 + 2, c0 : c0 + 2], dtype=np.float64).tolist()
    h, w = len(window), len(window[0])
    u, v = min(max(x - 0.5 - c0, 0.0), w - 1.0), min(max(y - 0.5 - r0, 0.0), h - 1.0)
    j0, i0 = min(math.floor(u), max(w - 2, 0)), min(math.floor(v), max(h - 2, 0))
    j1, i1 = min(j0 + 1, w - 1), min(i0 + 1, h - 1)
    fu, fv = u - j0, v - i0
    f00, f01, f10, f11 = window[i0][j0], window[i0][j1], window[i1][j0], window[i1][j1]
    dx = (1 - fv) * ((1 - fu) * f00[0] + fu * f01[0]) + fv * ((1 - fu) * f10[0] + fu * f11[0])
    dy = (1 - fv) * ((1 - fu) * f00[1] + fu * f01[1]) + fv * ((1 - fu) * f10[1] + fu * f11[1])
    return dx, dy


WINDOW_PIXELS = 64 * 64
"""Pixels of window per point up to which :func:`sample_flow` reads one window around all
the points rather than each point's own (a 64-px block of the flow store, about)."""


def sample_flow(field: Any, t: int, xy: np.ndarray) -> np.ndarray:
    """Bilinear flow ``field[t]`` (``field`` ``[n_pairs, H, W, 2]``, numpy basic indexing) at
    points ``xy`` ``[N, 2]`` as ``(x, y)``, clamped to the nearest pixel outside the image.
    Reads one window, the rows and columns around all the points, when that is small, else
    each point's own 2x2 pixels: a stored field decodes only the blocks the points need, and
    points spread over a 1080p frame never read (or copy) the whole of it."""
    if len(xy) == 0:
        return np.zeros((0, 2))
    if len(xy) == 1:  # one point (the assist's propagation): plain floats are 5x faster
        return np.array([flow_at(field, t, float(xy[0, 0]), float(xy[0, 1]))])
    h, w = field.shape[1], field.shape[2]
    u = np.clip(xy[:, 0] - 0.5, 0, w - 1)
    v = np.clip(xy[:, 1] - 0.5, 0, h - 1)
    c0 = np.minimum(np.floor(u).astype(int), w - 2)
    r0 = np.minimum(np.floor(v).astype(int), h - 2)
    top, left = r0.min(), c0.min()
    fu, fv = (u - c0)[:, None], (v - r0)[:, None]
    if (r0.max() + 2 - top) * (c0.max() + 2 - left) <= WINDOW_PIXELS * len(xy):
        window = np.asarray(field[t, top : r0.max() + 2, left : c0.max() + 2], np.float64)
        r, c = r0 - top, c0 - left
        corners = window[r, c], window[r, c + 1], window[r + 1, c], window[r + 1, c + 1]
    else:
        own = np.stack(
            [
                np.asarray(field[t, r : r + 2, c : c + 2], np.float64)
                for r, c in zip(r0, c0, strict=True)
            ]
        )  # [N, 2, 2, 2]
        corners = own[:, 0, 0], own[:, 0, 1], own[:, 1, 0], own[:, 1, 1]
    top_left, top_right, bottom_left, bottom_right = corners
    return (
        top_left * (1 - fu) * (1 - fv)
        + top_right * fu * (1 - fv)
        + bottom_left * (1 - fu) * fv
        + bottom_right * fu * fv
    )
