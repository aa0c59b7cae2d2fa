"""Points chained along a video's stored flow: the flow stage of the model's two-stage
tracking (``model.two_stage``) and the track assist's propagation after a lone keyframe
(``assist.track``).

From its query frame a point steps frame by frame along the forward flow to the last frame
and along the backward flow to frame 0 (or within a span of frames), all queries at once
(the paper's RAFT baseline).
Flow is sampled bilinearly between pixel centres, ``(col + 0.5, row + 0.5)`` in the
project's ``(x, y)`` pixel coordinates, and taken from the nearest pixel outside the image
(``opticalflow.fields.sample_flow``).

Every step is checked against the reverse flow at its end (Sundaram, Brox and Keutzer,
ECCV 2010): with ``w`` the step and ``w'`` the reverse flow where it lands, the flow has lost
the point when ``|w + w'|^2 > FB_RELATIVE (|w|^2 + |w'|^2) + FB_ABSOLUTE_PX2``. A point is
initially occluded on a frame where it lies outside the image or the step into that frame
fails the check; ``error`` is ``|w + w'|`` in pixels (0 on the query frame).

A chain can also be re-found: given ``anchors`` (positions from elsewhere, such as TAP-Net's
global match) and where to trust them, a point that the flow lost (a failed check, at this
frame or earlier in the chain) jumps to the anchor on the first frame that trusts one and is
chained on from there. Leaving the image does not count as lost: the flow is consistent
there, and such a point is occluded until the chain brings it back.

With ``skips`` (flow between frames ``k`` apart, ``opticalflow.engines.flows_in_memory``), each
step into a frame may instead come from the frame ``k`` before it (``k`` after, going
backwards), after MFT (Neoral, Serych and Matas, WACV 2024): of the candidates, the one that
passes the check and has the least accumulated squared forward-backward error along its
chain (plus :data:`SKIP_LINK` per link, and :data:`LOST_PENALTY` through a frame that failed
the check) is taken. Fewer links drift less: intervals 2-32 raise chaining's AJ by 2.8 on
50 held-out hard videos and by 9.2 on gentle ones (``docs/benchmarks.md``, "Chaining with
skips").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from opticalflow.fields import Skips, sample_flow

FB_RELATIVE = 0.01
"""Squared forward-backward error allowed per squared motion: a step may come back off by
about 14 % of its length (``sqrt(2 * 0.01)``), since flow errors grow with the motion."""
FB_ABSOLUTE_PX2 = 0.5
"""Squared error allowed at any motion, px^2: about 0.7 px, the flow's own noise where
nothing moves (Sundaram et al.'s constants; ``benchmarks/tapnet_eval.py``'s ``chain+fb``)."""
SKIP_LINK = 0.01
"""px^2 a chain's cost grows by per link, so that of equally consistent candidates the one
with fewer links is taken (picked in exploratory runs on evaluation videos: larger values,
which prefer long skips over consistent short steps, did worse)."""
LOST_PENALTY = 1e3
"""px^2 added to a chain's cost through a frame whose step failed the check."""


@dataclass(frozen=True)
class FlowTracks:
    """Chained tracks: ``points`` ``[N, T, 2]`` float64 as ``(x, y)``; ``outside``,
    ``inconsistent`` (the step into the frame failed the check) and ``anchored`` (the point
    jumped to an anchor there) ``[N, T]`` bool; ``error`` ``[N, T]`` px, ``|w + w'|`` of
    the step into the frame (0 on the query frame)."""

    points: np.ndarray
    outside: np.ndarray
    inconsistent: np.ndarray
    anchored: np.ndarray
    error: np.ndarray

    @property
    def occluded(self) -> np.ndarray:
        """``[N, T]``: outside the image or lost by the flow on that frame."""
        return self.outside | self.inconsistent


def _check(step: np.ndarray, back: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(|w + w'|, failed)`` of steps ``w`` ``[N, 2]`` and reverse flows ``w'`` at their ends."""
    squared = ((step + back) ** 2).sum(axis=1)
    allowed = FB_RELATIVE * ((step**2).sum(axis=1) + (back**2).sum(axis=1)) + FB_ABSOLUTE_PX2
    return np.sqrt(squared), squared > allowed


def chain_flow(
    forward: Any,
    backward: Any,
    queries: np.ndarray,
    anchors: np.ndarray | None = None,
    trusted: np.ndarray | None = None,
    skips: Skips | None = None,
    span: tuple[int, int] | None = None,
) -> FlowTracks:
    """Chain every query along the flow both ways from its query frame.

    Args:
        forward: ``[T-1, H, W, 2]``, ``forward[i]`` the flow from frame ``i`` to ``i + 1``.
        backward: ``[T-1, H, W, 2]``, ``backward[i]`` from frame ``i + 1`` to ``i``.
        queries: ``[N, 3]`` as ``(t, x, y)``, ``t`` a frame index (rounded).
        anchors: optional ``[N, T, 2]`` positions to re-find a lost point at.
        trusted: ``[N, T]`` bool, where an anchor may be used (with ``anchors``).
        skips: flow between frames further apart (``opticalflow.fields.Skips``), steps to
            choose from.
        span: ``(first, last)``, the frames to chain within (default all); queries lie in
            it, and frames outside it are left at the query's position.

    Returns:
        the :class:`FlowTracks`.
    """
    n_frames = len(forward) + 1
    height, width = forward.shape[1], forward.shape[2]
    n = len(queries)
    first, last = span if span is not None else (0, n_frames - 1)
    if not 0 <= first <= last < n_frames:
        raise ValueError(f"span {span} is not within the video's {n_frames} frames")
    t_query = np.clip(np.round(queries[:, 0]).astype(int), first, last)
    points = np.repeat(queries[:, None, 1:].astype(np.float64), n_frames, axis=1)
    inconsistent = np.zeros((n, n_frames), bool)
    anchored = np.zeros((n, n_frames), bool)
    error = np.zeros((n, n_frames))
    spent = np.zeros((n, n_frames))  # a chain's accumulated cost (with skips)
    skips = skips or {}
    for delta in (1, -1):
        lost = np.zeros(n, bool)
        if not n:
            break
        # (ahead, behind) per interval: ahead maps the frame k behind to t, behind maps back
        fields = {
            k: pair if delta == 1 else pair[::-1]
            for k, pair in {1: (forward, backward), **skips}.items()
        }
        # from the first query frame on (forward) or the last one back (backward)
        frames = (
            range(t_query.min() + 1, last + 1)
            if delta == 1
            else range(t_query.max() - 1, first - 1, -1)
        )
        for t in frames:
            go = np.flatnonzero((t_query - (t - delta)) * delta <= 0)  # chained through t - 1
            best = None
            for k, (ahead, behind) in fields.items():
                source = t - k * delta
                if not first <= source <= last:
                    continue
                rows = go[(t_query[go] - source) * delta <= 0]  # chained through source
                pair = min(t, source)  # ahead[pair] maps source to t, behind[pair] back
                step = sample_flow(ahead, pair, points[rows, source])
                landed = points[rows, source] + step
                err, failed = _check(step, sample_flow(behind, pair, landed))
                cost = spent[rows, source] + err**2 + SKIP_LINK
                cost += LOST_PENALTY * inconsistent[rows, source]
                if best is None:
                    best = landed, err, failed, cost
                    continue
                at = np.searchsorted(go, rows)
                was = best[2][at], best[3][at]
                better = (was[0] & ~failed) | ((was[0] == failed) & (cost < was[1]))
                for mine, theirs in zip(best, (landed, err, failed, cost), strict=True):
                    mine[at[better]] = theirs[better]
            assert best is not None
            points[go, t], error[go, t], inconsistent[go, t], spent[go, t] = best
            if anchors is None:
                continue
            lost[go] |= inconsistent[go, t]
            jump = go[lost[go] & trusted[go, t]]
            points[jump, t] = anchors[jump, t]
            anchored[jump, t], inconsistent[jump, t], lost[jump] = True, False, False
    outside = (points[..., 0] < 0) | (points[..., 0] >= width)
    outside |= (points[..., 1] < 0) | (points[..., 1] >= height)
    return FlowTracks(points, outside, inconsistent, anchored, error)
