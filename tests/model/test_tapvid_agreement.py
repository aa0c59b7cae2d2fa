"""Inter-rater agreement on a hand-computed pair of annotations of a 512x256 video."""

import numpy as np
import pytest

from model.tapvid.agreement import AGREEMENT_KEYS, agreement

W, H = 512, 256  # x is halved to reach the 256x256 scale, y is unchanged


def _pair():
    occ_a = np.array([[0, 0, 0, 0, 0], [1, 1, 0, 0, 1], [1, 1, 1, 1, 1]], bool)
    occ_b = np.array([[0, 0, 0, 0, 1], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]], bool)
    points_a = np.full((3, 5, 2), np.nan)
    points_a[~occ_a] = (100.0, 50.0)
    points_b = np.full((3, 5, 2), np.nan)
    points_b[~occ_b] = (100.0, 50.0)
    points_b[0, 0] = (300, 200)  # A's query frame: never compared
    points_b[0, 2] = (103, 50)  # 3 px in x at 512 wide: 1.5 px at 256
    points_b[0, 3] = (100, 53)  # 3 px in y: 3 px at 256
    points_b[1, 0] = (0, 0)  # before track 1's query frame (2): never compared
    return points_a, occ_a, points_b, occ_b


def test_hand_computed_agreement():
    out = agreement(*_pair(), W, H)
    assert set(out) == set(AGREEMENT_KEYS)
    # compared frames: track 0 at 1..4, track 1 at 3, 4; track 2 is never visible in A.
    # occlusion agrees except track 0 frame 4 (B occluded) and track 1 frame 4 (B visible)
    assert out["occlusion_accuracy"] == pytest.approx(4 / 6)
    # A-visible compared frames: track 0 at 1..4, track 1 at 3. Track 0 frame 4 has no
    # position in B, so it is never within.
    assert out["pts_within_1"] == pytest.approx(2 / 5)  # exact matches only
    assert out["pts_within_2"] == pytest.approx(3 / 5)  # + the 1.5 px frame
    for d in (4, 8, 16):
        assert out[f"pts_within_{d}"] == pytest.approx(4 / 5)  # + the 3 px frame
    assert out["average_pts_within_thresh"] == pytest.approx((2 + 3 + 4 + 4 + 4) / 25)


def test_identical_annotations_agree_fully():
    points_a, occ_a, _, _ = _pair()
    out = agreement(points_a, occ_a, points_a.copy(), occ_a.copy(), W, H)
    assert all(value == 1.0 for value in out.values())


def test_nothing_to_compare_is_nan():
    occluded = np.ones((2, 4), bool)
    points = np.full((2, 4, 2), np.nan)
    out = agreement(points, occluded, points, occluded, W, H)
    assert all(np.isnan(value) for value in out.values())


def test_bad_annotations_are_rejected():
    points_a, occ_a, points_b, occ_b = _pair()
    with pytest.raises(ValueError, match="points_b has non-finite"):
        agreement(points_a, occ_a, points_b, ~occ_b, W, H)
    with pytest.raises(ValueError, match="differ in shape"):
        agreement(points_a, occ_a, points_b[:2], occ_b[:2], W, H)
    with pytest.raises(ValueError, match="occ_a must be a bool"):
        agreement(points_a, occ_a.astype(int), points_b, occ_b, W, H)
