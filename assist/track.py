"""Keyframes -> dense track: one position (or occlusion) per frame.

This is the single place that turns a validated keyframe list into per-frame points, so the
assist engine can grow here without its callers changing. Rules (DESIGN.md, "Track assist"):
occluded before the first ``ENTER`` and from after an ``EXIT`` until the next ``ENTER``;
linear between keyframes; after the last keyframe of a segment without ``EXIT`` the point is
held (propagation along the flow replaces that once flow is available).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from assist.keyframes import Keyframe, segments

# "imported": a track from a TAP-Vid dataset. Its keyframes sit on every visible frame, so
# they are its dense track; it is never re-interpolated from the flow (linear where edited).
Interpolation = Literal["assist", "paper", "linear", "imported"]
INTERPOLATIONS: tuple[Interpolation, ...] = ("assist", "paper", "linear")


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
        return [
            None if occ else [float(p[0]), float(p[1])]
            for p, occ in zip(self.points, self.occluded, strict=True)
        ]


def dense_track(
    keyframes: list[Keyframe], n_frames: int, interpolation: Interpolation = "assist"
) -> DenseTrack:
    """Dense points for ``keyframes`` (already checked by ``parse_keyframes``) over ``n_frames``.

    Without flow every mode interpolates linearly; a non-linear request says so in ``note``.
    """
    points = np.full((n_frames, 2), np.nan)
    occluded = np.ones(n_frames, dtype=bool)
    for segment in segments(keyframes):
        kfs = segment.keyframes
        for a, b in zip(kfs[:-1], kfs[1:], strict=True):
            _linear(points, a, b)
        last = kfs[-1]
        end = last.t if segment.closed else n_frames - 1
        points[last.t : end + 1] = (last.x, last.y)
        occluded[segment.start : end + 1] = False
    note = None
    if interpolation not in ("linear", "imported"):
        note = f"{interpolation} needs optical flow, which is not available: interpolated linearly"
    return DenseTrack(points=points, occluded=occluded, method="linear", note=note)


def _linear(points: np.ndarray, a: Keyframe, b: Keyframe) -> None:
    """Fill frames ``a.t .. b.t`` on the straight line between two keyframes."""
    n = b.t - a.t
    if n == 0:
        points[a.t] = (a.x, a.y)
        return
    w = np.arange(n + 1)[:, None] / n
    points[a.t : b.t + 1] = (1 - w) * np.array([a.x, a.y]) + w * np.array([b.x, b.y])
