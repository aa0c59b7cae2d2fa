"""Query sampling for TAP-Vid evaluation, as the reference (tapnet) evaluation does it.

A *query* is a point ``(t, y, x)`` on a ground-truth track that a tracker is given; it must
then predict the whole track. Two protocols (paper appendix "Query sampling strategies"):

- ``strided``: every ``query_stride`` frames starting at frame 0, every track visible on
  that frame becomes a query. A track can give several queries; ``trackgroup`` maps each
  query back to its source track.
- ``first``: each track is queried once, at its first visible frame; tracks that are never
  visible are dropped.

Inputs are one video: ``target_occluded`` bool ``[N, T]``, ``target_points`` float
``[N, T, 2]`` as ``(x, y)`` (any consistent unit, usually pixels at 256x256), ``frames``
``[T, H, W, 3]``. Outputs carry a leading batch axis of 1, as the metrics expect.
Note the coordinate order: query points are ``(t, y, x)``, target points ``(x, y)``.
"""

from __future__ import annotations

import numpy as np


def _check_tracks(target_occluded: np.ndarray, target_points: np.ndarray, frames: np.ndarray):
    occluded = np.asarray(target_occluded)
    points = np.asarray(target_points)
    frames = np.asarray(frames)
    if occluded.dtype != np.bool_ or occluded.ndim != 2:
        raise ValueError(
            f"target_occluded must be a bool array [N, T], got {occluded.dtype} {occluded.shape}"
        )
    if points.shape != (*occluded.shape, 2):
        raise ValueError(
            f"target_points must be [N, T, 2] = {(*occluded.shape, 2)}, got {points.shape}"
        )
    if occluded.shape[1] < 1:
        raise ValueError("a video needs at least one frame (T >= 1)")
    if frames.ndim != 4 or frames.shape[0] != occluded.shape[1]:
        raise ValueError(
            f"frames must be [T, H, W, C] with T = {occluded.shape[1]}, got {frames.shape}"
        )
    return occluded, points, frames


def _queries(points: np.ndarray, tracks: np.ndarray, query_frames: np.ndarray) -> np.ndarray:
    """``[Q, 3]`` float64 ``(t, y, x)``: track ``tracks[q]`` at frame ``query_frames[q]``."""
    xy = points[tracks, query_frames].astype(np.float64)  # [Q, 2] as (x, y)
    return np.stack([query_frames.astype(np.float64), xy[:, 1], xy[:, 0]], axis=-1)


def sample_queries_strided(
    target_occluded: np.ndarray,
    target_points: np.ndarray,
    frames: np.ndarray,
    query_stride: int = 5,
) -> dict[str, np.ndarray]:
    """Queries on frames ``0, query_stride, 2 * query_stride, ...`` for every visible track.

    Queries are ordered by query frame, then by track index. Returns
    ``video`` ``[1, T, H, W, C]``, ``query_points`` ``[1, Q, 3]`` float64 as ``(t, y, x)``,
    ``target_points`` ``[1, Q, T, 2]`` as ``(x, y)`` (the whole source track of each query),
    ``occluded`` ``[1, Q, T]`` bool and ``trackgroup`` ``[1, Q]`` int64 (source track index).
    """
    occluded, points, frames = _check_tracks(target_occluded, target_points, frames)
    if int(query_stride) != query_stride or query_stride < 1:
        raise ValueError(f"query_stride must be a positive integer, got {query_stride!r}")
    query_frames = np.arange(0, occluded.shape[1], int(query_stride))
    # nonzero over [F, N] yields (frame slot, track) pairs sorted by frame slot, then track.
    slot, tracks = np.nonzero(~occluded[:, query_frames].T)
    return {
        "video": frames[np.newaxis],
        "query_points": _queries(points, tracks, query_frames[slot])[np.newaxis],
        "target_points": points[tracks][np.newaxis],
        "occluded": occluded[tracks][np.newaxis],
        "trackgroup": tracks.astype(np.int64)[np.newaxis],
    }


def sample_queries_first(
    target_occluded: np.ndarray, target_points: np.ndarray, frames: np.ndarray
) -> dict[str, np.ndarray]:
    """One query per track that is ever visible, at its first visible frame.

    Tracks never visible are dropped (so ``Q <= N``; ``Q`` may be 0); the others keep their
    order. Returns ``video`` ``[1, T, H, W, C]``, ``query_points`` ``[1, Q, 3]`` float64 as
    ``(t, y, x)``, ``target_points`` ``[1, Q, T, 2]`` as ``(x, y)`` and ``occluded``
    ``[1, Q, T]`` bool.
    """
    occluded, points, frames = _check_tracks(target_occluded, target_points, frames)
    keep = (~occluded).any(axis=1)
    occluded, points = occluded[keep], points[keep]
    first_visible = np.argmax(~occluded, axis=1)  # [Q]: index of the first False
    return {
        "video": frames[np.newaxis],
        "query_points": _queries(points, np.arange(len(points)), first_visible)[np.newaxis],
        "target_points": points[np.newaxis],
        "occluded": occluded[np.newaxis],
    }
