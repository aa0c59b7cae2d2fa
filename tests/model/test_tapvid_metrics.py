"""TAP-Vid metrics: hand-computed cases for every rule, then invariants and an oracle.

Unless said otherwise the cases are one video (B = 1) with ground truth at (10, 10).
"""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from model.tapvid import METRIC_KEYS, THRESHOLDS, average_over_videos, compute_tapvid_metrics


def _metrics(query_t, gt_occ, pred_occ, offsets, mode="first", trackwise=False):
    """Metrics for [N, T] tracks with gt at (10, 10) and predictions gt + offsets [N, T, 2]."""
    gt_occ, pred_occ = np.asarray(gt_occ, bool), np.asarray(pred_occ, bool)
    n, t = gt_occ.shape
    gt = np.full((n, t, 2), 10.0)
    query = np.zeros((n, 3))
    query[:, 0] = query_t
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0/0 must not warn
        out = compute_tapvid_metrics(
            query[None],
            gt_occ[None],
            gt[None],
            pred_occ[None],
            (gt + offsets)[None],
            mode,
            get_trackwise_metrics=trackwise,
        )
    return {k: v[0] for k, v in out.items()}


def _offsets(*per_frame):
    return np.array([per_frame], np.float64)  # [1, T, 2]


def test_returns_every_key_as_one_value_per_video():
    out = _metrics(0, [[False] * 3], [[False] * 3], _offsets((0, 0), (0, 0), (0, 0)))
    assert set(out) == set(METRIC_KEYS)
    assert all(np.ndim(v) == 0 for v in out.values())


def test_distance_exactly_on_the_threshold_is_not_within():
    # frames 1, 2 evaluated; frame 1 is exactly 1 px off, frame 2 half a pixel
    out = _metrics(0, [[False] * 3], [[False] * 3], _offsets((50, 50), (1, 0), (0.5, 0)))
    assert out["pts_within_1"] == 0.5
    assert out["pts_within_2"] == 1.0
    # frame 1 is predicted visible but not within 1 px: a false positive and a false negative
    assert out["jaccard_1"] == pytest.approx(1 / 3)
    assert out["jaccard_2"] == 1.0
    assert out["average_jaccard"] == pytest.approx((1 / 3 + 4) / 5)
    assert out["average_pts_within_thresh"] == pytest.approx((0.5 + 4) / 5)
    assert out["occlusion_accuracy"] == 1.0


@pytest.mark.parametrize("d", THRESHOLDS)
def test_every_threshold_is_strict(d):
    out = _metrics(0, [[False] * 2], [[False] * 2], _offsets((0, 0), (0, d)))
    assert out[f"pts_within_{d}"] == 0.0
    assert out[f"jaccard_{d}"] == 0.0
    assert all(out[f"pts_within_{e}"] == 1.0 for e in THRESHOLDS if e > d)


def test_hand_computed_jaccard_with_false_positives_of_both_kinds():
    gt_occ = [[False, False, False, False, True, True]]
    pred_occ = [[True, False, False, True, False, True]]
    offsets = _offsets(
        (99, 99),  # frame 0: the query frame, never evaluated (wrong on purpose)
        (0.5, 0),  # TP at every threshold
        (3, 0),  # visible, 3 px off: FP + FN below 4 px, TP from 4 px
        (0, 0),  # predicted occluded but gt visible: FN (yet within, for pts_within)
        (0, 0),  # predicted visible, gt occluded: FP at every threshold
        (0, 0),  # both occluded: true negative
    )
    out = _metrics(0, gt_occ, pred_occ, offsets)
    assert out["occlusion_accuracy"] == pytest.approx(3 / 5)  # frames 1, 2, 5 agree
    for d in (1, 2):
        assert out[f"pts_within_{d}"] == pytest.approx(2 / 3)  # frames 1, 3 of 1, 2, 3
        assert out[f"jaccard_{d}"] == pytest.approx(1 / (3 + 2))  # TP 1; FP frames 2 and 4
    for d in (4, 8, 16):
        assert out[f"pts_within_{d}"] == 1.0
        assert out[f"jaccard_{d}"] == pytest.approx(2 / (3 + 1))  # TP 1, 2; FP frame 4
    assert out["average_jaccard"] == pytest.approx((0.2 + 0.2 + 0.5 * 3) / 5)
    assert out["average_pts_within_thresh"] == pytest.approx((2 / 3 * 2 + 3) / 5)


def test_first_evaluates_only_later_frames_and_strided_all_but_the_query():
    visible = [[False] * 5]
    # query at 2; within 1 px at frames 0, 1, 3; far at 2 (the query) and 4
    offsets = _offsets((0, 0), (0, 0), (50, 0), (0, 0), (50, 0))
    first = _metrics(2, visible, visible, offsets, mode="first")
    strided = _metrics(2, visible, visible, offsets, mode="strided")
    assert first["pts_within_1"] == 0.5  # frames 3, 4
    assert strided["pts_within_1"] == 0.75  # frames 0, 1, 3, 4
    assert first["jaccard_1"] == pytest.approx(1 / 3)  # TP 3; gt visible 3, 4; FP 4
    assert strided["jaccard_1"] == pytest.approx(3 / 5)


@pytest.mark.parametrize(
    ("query_t", "expected"),
    [
        (2.5, 2 / 3),  # rounds (half to even) to 2: frames 3, 4, 5
        (3.5, 1.0),  # rounds to 4: frame 5 only
        (2.4, 2 / 3),  # 2
        (2.6, 0.5),  # 3: frames 4, 5
        (-0.5, 2 / 5),  # -0.0 is frame 0: frames 1..5
    ],
)
def test_query_frame_is_rounded_half_to_even(query_t, expected):
    visible = [[False] * 6]
    # within at frames 3 and 5 only
    offsets = _offsets((50, 0), (50, 0), (50, 0), (0, 0), (50, 0), (0, 0))
    assert _metrics(query_t, visible, visible, offsets)["pts_within_1"] == pytest.approx(expected)


def test_fully_occluded_track_gives_nan_where_nothing_is_counted():
    occluded = [[True] * 4]
    out = _metrics(0, occluded, occluded, np.zeros((1, 4, 2)))
    assert out["occlusion_accuracy"] == 1.0
    for d in THRESHOLDS:
        assert np.isnan(out[f"pts_within_{d}"])  # no visible frame: 0/0
        assert np.isnan(out[f"jaccard_{d}"])  # no visible frame, no FP: 0/0
    assert np.isnan(out["average_jaccard"]) and np.isnan(out["average_pts_within_thresh"])
    # predicting it visible makes Jaccard 0 / FP = 0, not NaN
    out = _metrics(0, occluded, [[True, False, True, True]], np.zeros((1, 4, 2)))
    assert out["jaccard_1"] == 0.0
    assert out["occlusion_accuracy"] == pytest.approx(2 / 3)


def test_query_on_the_last_frame_in_first_mode_evaluates_nothing():
    out = _metrics(3, [[False] * 4], [[False] * 4], np.zeros((1, 4, 2)))
    assert all(np.isnan(v) for v in out.values())


def test_trackwise_pools_per_query_and_per_video_pools_all_frames():
    gt_occ = [[False, False, True, True], [False, False, False, False]]
    pred_occ = [[False] * 4, [False] * 4]
    offsets = np.zeros((2, 4, 2))
    offsets[1, 1:] = 20  # track 1: 3 evaluated visible frames, none within 16 px
    per_query = _metrics(0, gt_occ, pred_occ, offsets, trackwise=True)
    assert per_query["pts_within_16"].shape == (2,)
    np.testing.assert_allclose(per_query["pts_within_16"], [1.0, 0.0])
    np.testing.assert_allclose(per_query["occlusion_accuracy"], [1 / 3, 1.0])
    np.testing.assert_allclose(per_query["jaccard_16"], [1 / 3, 0.0])  # TP 1 / (1 + FP 2)
    np.testing.assert_allclose(per_query["average_jaccard"], [1 / 3, 0.0])
    pooled = _metrics(0, gt_occ, pred_occ, offsets)
    assert pooled["pts_within_16"] == pytest.approx(1 / 4)  # not the mean of the tracks
    assert pooled["occlusion_accuracy"] == pytest.approx(4 / 6)
    assert pooled["jaccard_16"] == pytest.approx(1 / (4 + 5))


def test_batch_elements_are_separate_videos():
    gt = np.zeros((2, 1, 3, 2))
    pred = gt.copy()
    pred[1, 0, 2] = (5, 0)
    occ = np.zeros((2, 1, 3), bool)
    out = compute_tapvid_metrics(np.zeros((2, 1, 3)), occ, gt, occ, pred, "first")
    np.testing.assert_allclose(out["pts_within_4"], [1.0, 0.5])


def test_bad_input_is_rejected():
    q, occ, pts = np.zeros((1, 1, 3)), np.zeros((1, 1, 4), bool), np.zeros((1, 1, 4, 2))
    with pytest.raises(ValueError, match="query_mode"):
        compute_tapvid_metrics(q, occ, pts, occ, pts, "middle")
    with pytest.raises(ValueError, match="pred_tracks"):
        compute_tapvid_metrics(q, occ, pts, occ, pts[:, :, :3], "first")
    with pytest.raises(ValueError, match="bool"):
        compute_tapvid_metrics(q, occ, pts, occ.astype(np.float32), pts, "first")
    for t in (4.5, -0.6, np.nan):  # round to 4 (T = 4), -1, NaN
        with pytest.raises(ValueError, match="query frames"):
            compute_tapvid_metrics(np.full((1, 1, 3), t), occ, pts, occ, pts, "strided")


def test_average_over_videos_is_a_plain_mean_over_videos():
    a = {"average_jaccard": np.array([0.5]), "occlusion_accuracy": np.array([1.0])}
    b = {"average_jaccard": np.array([1.0, 0.0]), "occlusion_accuracy": np.array([0.5, 0.5])}
    out = average_over_videos([a, b])
    assert out == {"average_jaccard": pytest.approx(0.5), "occlusion_accuracy": 2 / 3}
    c = {"average_jaccard": np.array([np.nan]), "occlusion_accuracy": np.array([1.0])}
    assert np.isnan(average_over_videos([a, c])["average_jaccard"])
    with pytest.raises(ValueError, match="keys"):
        average_over_videos([a, {"average_jaccard": np.array([1.0])}])
    with pytest.raises(ValueError, match="no videos"):
        average_over_videos([])
    with pytest.raises(ValueError, match=r"\[B\]"):
        average_over_videos([{"average_jaccard": np.zeros((1, 3))}])


def _reference(query_points, gt_occluded, gt_tracks, pred_occluded, pred_tracks, mode):
    """The reference's formulation (eye / cumsum frame table, FP as a union): an oracle."""
    eye = np.eye(gt_tracks.shape[2], dtype=np.int32)
    table = np.cumsum(eye, axis=1) - eye if mode == "first" else 1 - eye
    evaluation = table[np.round(query_points[..., 0]).astype(np.int32)] > 0
    visible, pred_visible = ~gt_occluded, ~pred_occluded
    out = {
        "occlusion_accuracy": np.sum((pred_occluded == gt_occluded) & evaluation, (1, 2))
        / np.sum(evaluation, (1, 2))
    }
    for d in THRESHOLDS:
        within = np.sum(np.square(pred_tracks - gt_tracks), axis=-1) < d**2
        correct = within & visible
        n_visible = np.sum(visible & evaluation, (1, 2))
        out[f"pts_within_{d}"] = np.sum(correct & evaluation, (1, 2)) / n_visible
        tp = np.sum(correct & pred_visible & evaluation, (1, 2))
        fp = np.sum((((~visible) & pred_visible) | (~within & pred_visible)) & evaluation, (1, 2))
        out[f"jaccard_{d}"] = tp / (n_visible + fp)
    return out


@st.composite
def _cases(draw):
    n, t = draw(st.integers(1, 4)), draw(st.integers(2, 9))
    coords = st.floats(0, 40, allow_nan=False).map(lambda v: round(v * 4) / 4)  # exact ties
    gt = draw(arrays(np.float64, (1, n, t, 2), elements=coords))
    pred = draw(arrays(np.float64, (1, n, t, 2), elements=coords))
    gt_occ = draw(arrays(np.bool_, (1, n, t)))
    pred_occ = draw(arrays(np.bool_, (1, n, t)))
    query = np.zeros((1, n, 3))
    query[..., 0] = draw(
        arrays(np.float64, (1, n), elements=st.floats(-0.5, t - 0.5, exclude_max=True))
    )
    return query, gt_occ, gt, pred_occ, pred, draw(st.sampled_from(["first", "strided"]))


@settings(max_examples=80, deadline=None)
@given(_cases())
def test_agrees_with_the_reference_formulation_and_stays_in_range(case):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the oracle divides 0/0 freely
        expected = _reference(*case)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = compute_tapvid_metrics(*case)
    for key, value in expected.items():
        np.testing.assert_allclose(out[key], value, err_msg=key)
    for value in out.values():
        finite = value[~np.isnan(value)]
        assert np.all((finite >= 0) & (finite <= 1))


@settings(max_examples=60, deadline=None)
@given(_cases(), st.booleans())
def test_perfect_prediction_scores_one_wherever_defined(case, trackwise):
    query, gt_occ, gt, _, _, mode = case
    out = compute_tapvid_metrics(query, gt_occ, gt, gt_occ, gt.copy(), mode, trackwise)
    evaluated = compute_tapvid_metrics(query, gt_occ, gt, ~gt_occ, gt, mode, trackwise)[
        "occlusion_accuracy"
    ]  # 0 where frames are evaluated, NaN where none are
    has_visible = ~np.isnan(out["pts_within_1"])
    np.testing.assert_array_equal(np.isnan(out["occlusion_accuracy"]), np.isnan(evaluated))
    for key, value in out.items():
        defined = ~np.isnan(value)
        np.testing.assert_array_equal(value[defined], 1.0, err_msg=key)
        if key != "occlusion_accuracy":
            np.testing.assert_array_equal(defined, has_visible, err_msg=key)
