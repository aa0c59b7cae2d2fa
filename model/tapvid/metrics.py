"""TAP-Vid metrics (paper, "Evaluation and Metrics"), exactly as the reference evaluation.

Per query and frame, a frame is *evaluated* unless it is the query frame itself; in
``first`` mode only frames after the query frame are evaluated (``strided``: every frame
except the query frame). The query frame ``t`` is rounded with ``np.round`` (half to even:
2.5 -> 2, 3.5 -> 4) before the comparison. Over the evaluated frames:

- ``occlusion_accuracy``: fraction whose predicted occlusion equals the ground truth.
- ``pts_within_d`` (``<delta^d``): among ground-truth-visible frames, the fraction whose
  prediction is *within* ``d`` pixels, i.e. squared distance ``< d**2`` (strict: a distance
  of exactly ``d`` is not within). The predicted occlusion flag plays no part here.
- ``jaccard_d``: ``TP / (TP + FN + FP)`` where TP = gt visible, predicted visible and
  within; FN = gt visible and not TP; FP = predicted visible and not TP (gt occluded, or not
  within). Since TP + FN is the number of gt-visible frames, this is
  ``TP / (gt visible + FP)``.
- ``average_jaccard``, ``average_pts_within_thresh``: plain means over d in 1, 2, 4, 8, 16.

Counts are pooled over all queries and frames of a video (one value per batch element,
``[B]``), or per query (``[B, N]``) with ``get_trackwise_metrics``. A ratio with nothing to
count (0/0) is NaN, never silently 0; no warnings escape. Coordinates are pixels at the
evaluation scale (256x256 in TAP-Vid). A position that is NaN is never within.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Literal

import numpy as np

EVAL_SIZE = 256  # TAP-Vid evaluates at 256x256; the thresholds are pixels at this scale
THRESHOLDS: tuple[int, ...] = (1, 2, 4, 8, 16)
QueryMode = Literal["first", "strided"]
METRIC_KEYS: tuple[str, ...] = (
    "occlusion_accuracy",
    *(f"pts_within_{d}" for d in THRESHOLDS),
    *(f"jaccard_{d}" for d in THRESHOLDS),
    "average_jaccard",
    "average_pts_within_thresh",
)


def _check_shapes(query_points, gt_occluded, gt_tracks, pred_occluded, pred_tracks) -> None:
    if gt_occluded.ndim != 3:
        raise ValueError(f"gt_occluded must be [B, N, T], got shape {gt_occluded.shape}")
    b, n, t = gt_occluded.shape
    expected = {
        "query_points": (query_points, (b, n, 3)),
        "gt_tracks": (gt_tracks, (b, n, t, 2)),
        "pred_occluded": (pred_occluded, (b, n, t)),
        "pred_tracks": (pred_tracks, (b, n, t, 2)),
    }
    for name, (array, shape) in expected.items():
        if array.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    for name, array in (("gt_occluded", gt_occluded), ("pred_occluded", pred_occluded)):
        if array.dtype != np.bool_:
            raise ValueError(f"{name} must be a bool array, got {array.dtype} (threshold it)")


def _evaluation_mask(query_points: np.ndarray, n_frames: int, query_mode: str) -> np.ndarray:
    """``[B, N, T]`` bool: which frames count for each query."""
    query_frame = np.round(query_points[..., 0])  # half to even, as the reference
    if not np.all(np.isfinite(query_frame)) or np.any(
        (query_frame < 0) | (query_frame >= n_frames)
    ):
        raise ValueError(f"query frames must round to 0..{n_frames - 1}")
    query_frame = query_frame.astype(np.int64)[..., np.newaxis]  # [B, N, 1]
    frames = np.arange(n_frames)
    if query_mode == "first":
        return frames > query_frame
    if query_mode == "strided":
        return frames != query_frame
    raise ValueError(f"query_mode must be 'first' or 'strided', got {query_mode!r}")


def compute_tapvid_metrics(
    query_points: np.ndarray,
    gt_occluded: np.ndarray,
    gt_tracks: np.ndarray,
    pred_occluded: np.ndarray,
    pred_tracks: np.ndarray,
    query_mode: QueryMode,
    get_trackwise_metrics: bool = False,
) -> dict[str, np.ndarray]:
    """The TAP-Vid metrics of predictions against ground truth (rules: module docstring).

    Args:
        query_points: ``[B, N, 3]`` as ``(t, y, x)``; only ``t`` is used.
        gt_occluded: ``[B, N, T]`` bool.
        gt_tracks: ``[B, N, T, 2]`` as ``(x, y)`` pixels at the evaluation scale.
        pred_occluded: ``[B, N, T]`` bool.
        pred_tracks: ``[B, N, T, 2]`` as ``(x, y)``, same scale.
        query_mode: ``"first"`` (evaluate frames after the query frame) or ``"strided"``
            (every frame except the query frame).
        get_trackwise_metrics: pool per query instead of per video.

    Returns:
        ``{key: float64 array}`` for every key of ``METRIC_KEYS``, each ``[B]`` (or
        ``[B, N]`` trackwise), in ``[0, 1]`` or NaN where the ratio is 0/0.
    """
    query_points, gt_tracks, pred_tracks = (
        np.asarray(a, dtype=np.float64) for a in (query_points, gt_tracks, pred_tracks)
    )
    gt_occluded, pred_occluded = np.asarray(gt_occluded), np.asarray(pred_occluded)
    _check_shapes(query_points, gt_occluded, gt_tracks, pred_occluded, pred_tracks)
    evaluated = _evaluation_mask(query_points, gt_occluded.shape[2], query_mode)
    axis = (2,) if get_trackwise_metrics else (1, 2)
    visible = ~gt_occluded & evaluated
    pred_visible = ~pred_occluded & evaluated

    metrics: dict[str, np.ndarray] = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        agree = (pred_occluded == gt_occluded) & evaluated
        metrics["occlusion_accuracy"] = agree.sum(axis) / evaluated.sum(axis)
        n_visible = visible.sum(axis)
        squared_distance = np.sum(np.square(pred_tracks - gt_tracks), axis=-1)  # [B, N, T]
        for d in THRESHOLDS:
            correct = visible & (squared_distance < d * d)
            true_positives = np.sum(correct & pred_visible, axis)
            false_positives = np.sum(pred_visible & ~correct, axis)
            metrics[f"pts_within_{d}"] = correct.sum(axis) / n_visible
            metrics[f"jaccard_{d}"] = true_positives / (n_visible + false_positives)
    metrics["average_jaccard"] = np.mean([metrics[f"jaccard_{d}"] for d in THRESHOLDS], axis=0)
    metrics["average_pts_within_thresh"] = np.mean(
        [metrics[f"pts_within_{d}"] for d in THRESHOLDS], axis=0
    )
    return metrics


def average_over_videos(per_video: Iterable[Mapping[str, np.ndarray]]) -> dict[str, float]:
    """Dataset metrics: the plain mean over videos of per-video metric dicts.

    Each dict is one ``compute_tapvid_metrics`` result (values ``[B]``, each element one
    video, or scalars). As in the reference evaluation, every video weighs the same and a
    NaN value (a video with nothing to count) makes that dataset metric NaN.
    """
    columns: dict[str, list[np.ndarray]] = {}
    for metrics in per_video:
        if columns and set(metrics) != set(columns):
            raise ValueError(f"metric dicts disagree on keys: {sorted(metrics)}")
        for key, value in metrics.items():
            value = np.atleast_1d(np.asarray(value, dtype=np.float64))
            if value.ndim != 1:
                raise ValueError(f"{key}: per-video metrics must be [B], got {value.shape}")
            columns.setdefault(key, []).append(value)
    if not columns:
        raise ValueError("no videos to average")
    return {key: float(np.mean(np.concatenate(values))) for key, values in columns.items()}
