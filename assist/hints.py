"""Where to click next: how much the flow doubts an assisted track, frame by frame, and where
the point probably goes behind something (an ``EXIT`` to propose).

The flow checks itself. On a visible frame ``t`` whose next frame is visible too, the
forward flow sends the track's point ``p`` to ``q = p + F_t(p)``, and the backward flow
should bring ``q`` back: the forward-backward error ``e_t = |q + B_t(q) - p|`` (pixels) is
small where the flow is consistent and large at occlusion boundaries and on surfaces the
flow cannot follow (the check of Sundaram et al., ECCV 2010, that MFT and DOT also use).
Drift between two clicks grows with the errors met since the nearer click, so the *doubt* of
frame ``t`` is the smaller of the errors summed from the previous keyframe up to ``t`` and
from ``t`` to the next keyframe (only the first after the last keyframe of an open segment).

- The frame to click next is the visible frame, not a keyframe, of the largest doubt, when
  that doubt is at least :data:`MIN_DOUBT_PX`; otherwise there is none.
- After the last keyframe of a visible stretch (where the assist follows the flow alone and
  nothing corrects it), an ``EXIT`` is proposed on the frame before the first error of
  :data:`OCCLUSION_PX` or more, or else where the flow carried the point out of the image.

Reads two 2x2 windows of flow per visible frame (:func:`opticalflow.fields.flow_at`), as
:func:`assist.track.propagate` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from assist.keyframes import Keyframe
from opticalflow.fields import flow_at

MIN_DOUBT_PX = 1.0  # below this summed error (px) the track is as good as a click
OCCLUSION_PX = 3.0  # one frame's forward-backward error (px) that means "probably hidden"


@dataclass(frozen=True)
class Hints:
    """``doubt`` per frame (px, ``None`` where occluded or unknown), the frame to click next
    (or ``None``) and the frames where an ``EXIT`` is proposed."""

    doubt: list[float | None]
    next_click: int | None
    exits: list[int]


def forward_backward_errors(flow: Any, points: np.ndarray, occluded: np.ndarray) -> np.ndarray:
    """``e[t]`` (px) for every frame ``t`` visible with ``t + 1`` visible; NaN elsewhere."""
    n = len(points)
    errors = np.full(n, np.nan)
    for t in range(n - 1):
        if occluded[t] or occluded[t + 1]:
            continue
        x, y = points[t]
        dx, dy = flow_at(flow.forward, t, x, y)
        bx, by = flow_at(flow.backward, t, x + dx, y + dy)
        errors[t] = math.hypot(dx + bx, dy + by)
    return errors


def click_hints(
    flow: Any, points: np.ndarray, occluded: np.ndarray, keyframes: list[Keyframe]
) -> Hints:
    """The :class:`Hints` of a dense track (``points`` ``[T, 2]``, ``occluded`` ``[T]``)
    made from ``keyframes`` on ``flow`` (a :class:`opticalflow.fields.VideoFlow`)."""
    n = len(points)
    errors = forward_backward_errors(flow, points, occluded)
    keyed = sorted({kf.t for kf in keyframes})
    doubt = np.full(n, np.nan)
    exits: list[int] = []
    for start, end in _visible_runs(occluded):
        clicks = [t for t in keyed if start <= t <= end]
        step = np.nan_to_num(errors[start : end + 1])  # e[end] is NaN: nothing follows it
        from_left = _summed_from(clicks, step, start, forward=True)
        from_right = _summed_from(clicks, step, start, forward=False)
        doubt[start : end + 1] = np.fmin(from_left, from_right)
        last = clicks[-1] if clicks else start
        exit_at = _proposed_exit(errors, last, end, n)
        if exit_at is not None:
            exits.append(exit_at)
    candidates = [t for t in range(n) if not occluded[t] and t not in keyed]
    best = max(candidates, key=lambda t: doubt[t], default=None)
    next_click = best if best is not None and doubt[best] >= MIN_DOUBT_PX else None
    return Hints(
        doubt=[None if math.isnan(d) else round(float(d), 2) for d in doubt],
        next_click=next_click,
        exits=exits,
    )


def _visible_runs(occluded: np.ndarray) -> list[tuple[int, int]]:
    runs, start = [], None
    for t, occ in enumerate([*occluded.tolist(), True]):
        if not occ and start is None:
            start = t
        elif occ and start is not None:
            runs.append((start, t - 1))
            start = None
    return runs


def _summed_from(clicks: list[int], step: np.ndarray, start: int, *, forward: bool) -> np.ndarray:
    """Per frame of a visible run, the errors summed since the nearest click before it
    (``forward``) or after it; inf where there is no such click."""
    out = np.full(len(step), np.inf)
    for a, b in zip([None, *clicks], [*clicks, None], strict=True):
        if forward and a is not None:
            lo, hi = a - start, (b - start if b is not None else len(step) - 1)
            out[lo : hi + 1] = np.concatenate([[0.0], np.cumsum(step[lo:hi])])
        if not forward and b is not None:
            lo, hi = (a - start if a is not None else 0), b - start
            out[lo : hi + 1] = np.concatenate([np.cumsum(step[lo:hi][::-1])[::-1], [0.0]])
    return out


def _proposed_exit(errors: np.ndarray, last: int, end: int, n: int) -> int | None:
    """After a visible run's last click: the frame before the first error of
    :data:`OCCLUSION_PX`, else the run's end when the flow carried the point out of the
    image there (the run ends before the video does); ``None`` when neither."""
    for t in range(last + 1, end + 1):
        if errors[t - 1] >= OCCLUSION_PX:
            return t - 1
    return end if last < end < n - 1 else None
