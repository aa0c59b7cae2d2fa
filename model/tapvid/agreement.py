"""Inter-rater agreement: two annotations of the same points, scored with the TAP-Vid metrics.

This is the paper's human-agreement table (appendix "Validation on Inter-Rater
Agreement"): occlusion accuracy and ``<delta^x`` for x = 1, 2, 4, 8, 16 pixels at the
256x256 evaluation scale, and their average. There, a second round of raters was given the
first-frame points of the first round and tracked them through the following frames, so
here annotation A is the ground truth, each track is queried at A's first visible frame
and only later frames are compared: ``compute_tapvid_metrics`` in ``"first"`` mode.
Strided queries would start tracks mid-way, which no rater was asked to do.

Note the asymmetry: ``<delta^x`` is a fraction of A's visible frames, so swapping A and B
changes it (occlusion accuracy over the same frames would not change).
"""

from __future__ import annotations

import numpy as np

from model.tapvid.metrics import EVAL_SIZE, THRESHOLDS, compute_tapvid_metrics

AGREEMENT_KEYS: tuple[str, ...] = (
    "occlusion_accuracy",
    *(f"pts_within_{d}" for d in THRESHOLDS),
    "average_pts_within_thresh",
)


def agreement(
    points_a: np.ndarray,
    occ_a: np.ndarray,
    points_b: np.ndarray,
    occ_b: np.ndarray,
    width: int,
    height: int,
) -> dict[str, float]:
    """Agreement of annotation B with annotation A of the same N points of one video.

    Args:
        points_a, points_b: ``[N, T, 2]`` as ``(x, y)`` in pixels of the ``width x height``
            video (track ``n`` of A and of B are the same point). Positions on occluded
            frames are ignored and may be NaN; where A is visible and B occluded, B has no
            position and the frame counts as not within any threshold.
        occ_a, occ_b: bool ``[N, T]``.
        width, height: the video's size; points are rescaled to 256x256 for the thresholds.

    Returns:
        ``{key: float}`` for ``AGREEMENT_KEYS`` (in ``[0, 1]``), NaN when nothing can be
        compared (no track of A is visible after its first visible frame). Tracks never
        visible in A have no query and are left out.
    """
    scale = np.array([EVAL_SIZE / width, EVAL_SIZE / height])
    tracks = []
    for label, points, occluded in (("a", points_a, occ_a), ("b", points_b, occ_b)):
        points, occluded = np.asarray(points, dtype=np.float64), np.asarray(occluded)
        if occluded.dtype != np.bool_ or occluded.ndim != 2:
            raise ValueError(f"occ_{label} must be a bool array [N, T], got {occluded.shape}")
        if points.shape != (*occluded.shape, 2):
            raise ValueError(f"points_{label} must be {(*occluded.shape, 2)}, got {points.shape}")
        if not np.isfinite(points[~occluded]).all():
            raise ValueError(f"points_{label} has non-finite positions on visible frames")
        tracks.append((points * scale, occluded))
    (points_a, occ_a), (points_b, occ_b) = tracks
    if occ_a.shape != occ_b.shape:
        raise ValueError(f"the annotations differ in shape: {occ_a.shape} and {occ_b.shape}")
    queried = (~occ_a).any(axis=1)
    query_points = np.zeros((1, int(queried.sum()), 3))  # (t, y, x); only t is used
    query_points[0, :, 0] = np.argmax(~occ_a[queried], axis=1)  # A's first visible frame
    metrics = compute_tapvid_metrics(
        query_points,
        occ_a[queried][np.newaxis],
        points_a[queried][np.newaxis],
        occ_b[queried][np.newaxis],
        points_b[queried][np.newaxis],
        query_mode="first",
    )
    return {key: float(metrics[key][0]) for key in AGREEMENT_KEYS}
