"""Dataset statistics and the paper's trajectory clustering on small hand-made tracks.

Clustering cases use 12 frames and offsets that are exact in binary (multiples of 1/256),
so distances such as exactly 2 px are exact.
"""

import cv2
import numpy as np
import pytest

from model.tapvid.plots import plot_stats
from model.tapvid.stats import (
    cluster_trajectories,
    dataset_stats,
    occluded_fractions,
    trajectory_diameters,
    trajectory_distances,
    video_stats,
    visible_segments,
)

T = 12
PX = 1 / 256  # one pixel at the 256x256 scale, in normalised units


def _track(offset=(0.0, 0.0), wobble_px=0.0):
    """Common motion (5 px, 3 px per frame) plus an offset and an alternating x wobble."""
    t = np.arange(T)
    x = (5 * t + offset[0] + wobble_px * (-1) ** t) * PX
    y = (3 * t + offset[1]) * PX
    return np.stack([x, y], axis=-1)


def test_diameter_is_the_largest_visible_distance_in_image_fractions():
    points = np.array(
        [
            [[0.0, 0.0], [0.3, 0.4], [0.1, 0.1], [1.0, 1.0]],  # last frame occluded
            [[0.5, 0.5], [np.nan, np.nan], [0.9, 0.9], [0.9, 0.9]],  # one visible frame
            [[0.2, 0.2]] * 4,  # never visible
        ]
    )
    occluded = np.array([[0, 0, 0, 1], [0, 1, 1, 1], [1, 1, 1, 1]], bool)
    diameters = trajectory_diameters(points, occluded)
    assert diameters[0] == pytest.approx(0.5)
    assert diameters[1] == 0.0
    assert np.isnan(diameters[2])


def test_segments_and_occluded_fraction():
    occluded = np.array(
        [
            [0, 0, 1, 0, 1, 1, 0, 1],  # three runs
            [1] * 8,
            [0] * 8,
            [1, 0, 0, 0, 0, 0, 0, 0],
        ],
        bool,
    )
    np.testing.assert_array_equal(visible_segments(occluded), [3, 0, 1, 1])
    np.testing.assert_allclose(occluded_fractions(occluded), [4 / 8, 1, 0, 1 / 8])


def test_distance_ignores_a_constant_offset_and_exactly_2_px_does_not_merge():
    points = np.stack([_track(), _track(offset=(50, -20)), _track(wobble_px=2)])
    distances = trajectory_distances(points, np.zeros((3, T), bool))
    assert distances[0, 1] == 0.0
    assert distances[0, 2] == 2.0 and distances[1, 2] == 2.0
    assert np.all(np.isinf(np.diag(distances)))
    np.testing.assert_array_equal(cluster_trajectories(points, np.zeros((3, T), bool)), [0, 0, 1])


def test_single_linkage_merges_chains():
    # a-b and b-c are 1.5 px apart, a-c 3 px: still one cluster
    points = np.stack([_track(), _track(wobble_px=1.5), _track(offset=(9, 9), wobble_px=3)])
    occluded = np.zeros((3, T), bool)
    assert trajectory_distances(points, occluded)[0, 2] == 3.0
    np.testing.assert_array_equal(cluster_trajectories(points, occluded), [0, 0, 0])


@pytest.mark.parametrize(("co_visible", "labels"), [(9, [0, 1]), (10, [0, 0]), (12, [0, 0])])
def test_tracks_need_10_co_visible_frames_to_merge(co_visible, labels):
    points = np.stack([_track(), _track(offset=(30, 30))])
    occluded = np.zeros((2, T), bool)
    occluded[1, co_visible:] = True
    points[1, co_visible:] = np.nan  # positions on occluded frames are never used
    assert np.isfinite(trajectory_distances(points, occluded)[0, 1]) == (co_visible >= 10)
    np.testing.assert_array_equal(cluster_trajectories(points, occluded), labels)
    # an occluded frame in the first track counts against the overlap too
    occluded[0, 0] = True
    assert cluster_trajectories(points, occluded).tolist() == (
        [0, 0] if co_visible > 10 else [0, 1]
    )


def test_distances_use_only_co_visible_frames():
    points = np.stack([_track(), _track(offset=(7, 7))])
    points[1, 11] = (0.9, 0.1)  # far away, but occluded in track 1
    occluded = np.zeros((2, T), bool)
    occluded[1, 11] = True
    assert trajectory_distances(points, occluded)[0, 1] == pytest.approx(0.0)


def test_cluster_labels_are_numbered_by_lowest_track_and_invisible_tracks_stand_alone():
    points = np.stack([_track(), _track(wobble_px=6), _track(offset=(1, 2)), _track()])
    occluded = np.zeros((4, T), bool)
    occluded[3] = True
    np.testing.assert_array_equal(cluster_trajectories(points, occluded), [0, 1, 0, 2])


def test_video_and_dataset_stats():
    points = np.stack([_track(), _track(offset=(5, 0)), _track(wobble_px=4)])
    occluded = np.zeros((3, T), bool)
    occluded[2, 3:5] = True
    first = video_stats("a", points, occluded)
    assert first.n_points == 3 and first.n_clusters == 2
    np.testing.assert_array_equal(first.segments, [1, 1, 2])
    assert first.diameters[0] == pytest.approx(np.hypot(55, 33) * PX)
    stats = dataset_stats([("a", points, occluded), ("b", points[:1], occluded[:1])])
    np.testing.assert_array_equal(stats.points_per_video, [3, 1])
    np.testing.assert_array_equal(stats.clusters_per_video, [2, 1])
    assert len(stats.diameters) == len(stats.segments) == len(stats.occluded_fraction) == 4
    empty = dataset_stats([])
    assert len(empty.points_per_video) == len(empty.diameters) == 0
    with pytest.raises(ValueError, match="bool occluded"):
        video_stats("c", points, occluded.astype(int))


def test_plot_stats_writes_a_png(tmp_path):
    points = np.stack([_track(), _track(offset=(5, 0)), _track(wobble_px=4)])
    occluded = np.zeros((3, T), bool)
    occluded[1] = True  # a never-visible track: NaN diameter, left out of its histogram
    stats = dataset_stats([("a", points, occluded), ("b", points[:2], occluded[:2])])
    plot_stats(stats, tmp_path / "stats.png")
    image = cv2.imread(str(tmp_path / "stats.png"))
    assert image is not None and image.shape[1] > image.shape[0] > 100
    plot_stats(dataset_stats([]), tmp_path / "empty.png")  # an empty dataset still plots
    assert cv2.imread(str(tmp_path / "empty.png")) is not None
