"""Bilinear sampling of a flow field between pixel centres, one point (``flow_at``) against
SciPy's ``map_coordinates`` (order 1, the edge pixel repeated beyond the image) and by hand,
many at once (``sample_flow``) by hand and in its two ways of reading the field."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from opticalflow.fields import flow_at, sample_flow


def test_flow_at_is_bilinear_between_pixel_centres() -> None:
    field = np.zeros((1, 2, 2, 2))
    field[0, :, 1, 0] = 2.0  # dx = 2 in the right column
    assert flow_at(field, 0, 1.0, 1.0) == (pytest.approx(1.0), 0.0)  # half way between
    assert flow_at(field, 0, 0.2, 0.5) == (0.0, 0.0)  # beyond the edge: the nearest pixel


def test_flow_at_matches_map_coordinates_inside_and_beyond_the_edges() -> None:
    rng = np.random.default_rng(0)
    field = rng.normal(size=(2, 9, 13, 2)).astype(np.float32)
    xy = rng.uniform(-3, 16, size=(200, 2))
    rows, cols = xy[:, 1] - 0.5, xy[:, 0] - 0.5
    expected = np.stack(
        [map_coordinates(field[1, :, :, c], [rows, cols], order=1, mode="nearest") for c in (0, 1)],
        axis=1,
    )
    got = np.array([flow_at(field, 1, x, y) for x, y in xy])
    assert np.allclose(got, expected, atol=1e-5)


def test_sample_flow_is_bilinear_between_pixel_centres() -> None:
    field = np.zeros((1, 4, 5, 2))
    field[0, :, :, 0] = np.arange(5)[None, :]  # dx = column index
    field[0, :, :, 1] = 10 * np.arange(4)[:, None]  # dy = 10 * row index
    xy = np.array([[0.5, 0.5], [2.25, 1.75], [4.5, 3.5], [-3.0, 9.0]])
    expected = np.array([[0, 0], [1.75, 12.5], [4, 30], [0, 30]])  # the last: nearest pixel
    assert np.allclose(sample_flow(field, 0, xy), expected)


def test_points_far_apart_read_their_own_pixels_and_get_the_same_flow() -> None:
    field = np.random.default_rng(0).normal(size=(1, 200, 300, 2))
    xy = np.array([[3.3, 2.7], [296.1, 197.8], [150.5, 99.2], [-1.0, 250.0]])
    alone = np.concatenate([sample_flow(field, 0, p[None]) for p in xy])  # one small window
    assert np.allclose(sample_flow(field, 0, xy), alone)  # the window would be the frame
