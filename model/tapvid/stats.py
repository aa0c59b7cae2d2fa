"""Dataset statistics of point tracks (paper, "Point trajectory statistics" and the appendix
on agglomerative clustering of trajectories).

All functions take one video's tracks in *normalised* coordinates, as stored in the TAP-Vid
pickles: ``points`` ``[N, T, 2]`` as ``(x / W, y / H)`` and ``occluded`` bool ``[N, T]``;
positions on occluded frames are never used (they may be NaN).

- *Diameter*: the largest distance between two visible positions of a track, in normalised
  units, i.e. as a fraction of the image size with x measured against the width and y
  against the height (the image seen as a unit square, like the 256x256 evaluation view
  divided by 256); the diagonal is ``sqrt(2)``.
- *Segments*: the number of maximal runs of visible frames.
- *Occluded fraction*: the fraction of a track's frames that are occluded.
- *Trajectory clusters*: the paper's agglomerative clustering, computed at the 256x256
  scale. The distance between two tracks is the mean Euclidean distance between their
  co-visible positions after removing the mean offset between them; it is undefined (never
  merges the pair directly) with fewer than ``min_overlap`` = 10 co-visible frames, as the
  paper's text says (its listing's ``<= 10`` would demand 11). Clusters merge under single
  linkage while some distance is below 2 px. Merging while the smallest inter-cluster
  distance is under the threshold ends exactly at the connected components of the graph
  linking tracks closer than the threshold, which is how it is computed here.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from model.tapvid.metrics import EVAL_SIZE

CLUSTER_THRESHOLD_PX = 2.0
MIN_OVERLAP = 10


def trajectory_diameters(points: np.ndarray, occluded: np.ndarray) -> np.ndarray:
    """``[N]`` float64: largest distance between two visible positions of each track.

    In the units of ``points`` (fractions of the image for normalised points); 0 for a track
    visible on one frame, NaN for a track never visible.
    """
    diameters = np.full(len(points), np.nan)
    for n, (track, occ) in enumerate(zip(points, occluded, strict=True)):
        visible = track[~occ]  # [V, 2]
        if len(visible):
            gaps = visible[:, np.newaxis] - visible[np.newaxis]  # [V, V, 2]
            diameters[n] = np.sqrt(np.max(np.sum(np.square(gaps), axis=-1)))
    return diameters


def visible_segments(occluded: np.ndarray) -> np.ndarray:
    """``[N]`` int64: the number of maximal runs of visible frames of each track."""
    visible = ~np.asarray(occluded, dtype=bool)
    starts = visible[:, 1:] & ~visible[:, :-1]  # [N, T - 1]: visible after an occluded frame
    return np.sum(starts, axis=1) + visible[:, 0]


def occluded_fractions(occluded: np.ndarray) -> np.ndarray:
    """``[N]`` float64: the fraction of each track's frames that are occluded."""
    return np.mean(occluded, axis=1, dtype=np.float64)


def trajectory_distances(
    points: np.ndarray, occluded: np.ndarray, min_overlap: int = MIN_OVERLAP
) -> np.ndarray:
    """``[N, N]`` float64: offset-invariant mean distance between tracks, in 256-scale px.

    ``inf`` on the diagonal and where two tracks share fewer than ``min_overlap`` visible
    frames.
    """
    xy = np.asarray(points, dtype=np.float64) * EVAL_SIZE  # [N, T, 2] at 256x256
    visible = ~np.asarray(occluded, dtype=bool)
    n = len(xy)
    distances = np.full((n, n), np.inf)
    for i in range(n):
        both = visible[i] & visible  # [N, T]: frames where i and each track are visible
        counts = both.sum(axis=1)  # [N]
        diff = np.where(both[..., np.newaxis], xy[i] - xy, 0.0)  # [N, T, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            offset = diff.sum(axis=1) / counts[:, np.newaxis]  # [N, 2]
            residual = np.linalg.norm(diff - offset[:, np.newaxis], axis=-1)  # [N, T]
            mean = np.where(both, residual, 0.0).sum(axis=1) / counts
        defined = counts >= min_overlap
        defined[i] = False
        distances[i, defined] = mean[defined]
    return distances


def cluster_trajectories(
    points: np.ndarray,
    occluded: np.ndarray,
    threshold_px: float = CLUSTER_THRESHOLD_PX,
    min_overlap: int = MIN_OVERLAP,
) -> np.ndarray:
    """``[N]`` int64 cluster labels ``0..K-1`` (numbered by their lowest track) under the
    paper's single-linkage clustering; tracks closer than ``threshold_px`` share a label."""
    close = trajectory_distances(points, occluded, min_overlap) < threshold_px
    labels = np.full(len(close), -1, dtype=np.int64)
    n_clusters = 0
    for seed in range(len(close)):
        if labels[seed] >= 0:
            continue
        labels[seed] = n_clusters
        stack = [seed]
        while stack:  # flood the connected component of ``seed``
            members = np.flatnonzero(close[stack.pop()] & (labels < 0))
            labels[members] = n_clusters
            stack.extend(members.tolist())
        n_clusters += 1
    return labels


@dataclass(frozen=True, eq=False)
class VideoStats:
    """One video's statistics; per-track arrays are ``[N]``."""

    name: str
    diameters: np.ndarray
    segments: np.ndarray
    occluded_fraction: np.ndarray
    cluster_labels: np.ndarray

    @property
    def n_points(self) -> int:
        return len(self.diameters)

    @property
    def n_clusters(self) -> int:
        return len(np.unique(self.cluster_labels))


def video_stats(name: str, points: np.ndarray, occluded: np.ndarray) -> VideoStats:
    """All statistics of one video (normalised ``points`` ``[N, T, 2]``, ``occluded``)."""
    points, occluded = np.asarray(points, dtype=np.float64), np.asarray(occluded)
    if occluded.dtype != np.bool_ or points.shape != (*occluded.shape, 2):
        raise ValueError(
            f"{name}: need points [N, T, 2] and bool occluded [N, T], got "
            f"{points.shape} and {occluded.dtype} {occluded.shape}"
        )
    return VideoStats(
        name=name,
        diameters=trajectory_diameters(points, occluded),
        segments=visible_segments(occluded),
        occluded_fraction=occluded_fractions(occluded),
        cluster_labels=cluster_trajectories(points, occluded),
    )


@dataclass(frozen=True, eq=False)
class DatasetStats:
    """Statistics of a dataset: per-video values and all tracks' values pooled."""

    videos: tuple[VideoStats, ...]

    @property
    def points_per_video(self) -> np.ndarray:
        return np.array([v.n_points for v in self.videos], dtype=np.int64)

    @property
    def clusters_per_video(self) -> np.ndarray:
        return np.array([v.n_clusters for v in self.videos], dtype=np.int64)

    @property
    def diameters(self) -> np.ndarray:
        return np.concatenate([np.empty(0), *(v.diameters for v in self.videos)])

    @property
    def segments(self) -> np.ndarray:
        return np.concatenate([np.empty(0, np.int64), *(v.segments for v in self.videos)])

    @property
    def occluded_fraction(self) -> np.ndarray:
        return np.concatenate([np.empty(0), *(v.occluded_fraction for v in self.videos)])


def dataset_stats(videos: Iterable[tuple[str, np.ndarray, np.ndarray]]) -> DatasetStats:
    """Statistics of ``(name, points, occluded)`` videos; from ``read_dataset`` output:
    ``dataset_stats((n, p, o) for n, _, p, o in read_dataset(path, fmt))``."""
    return DatasetStats(tuple(video_stats(*video) for video in videos))
