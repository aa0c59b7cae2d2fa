"""The pure parts of pre-labels: keyframes that reproduce a suggestion, the tracker's visibility
(the score's are in ``test_evidence.py``)."""

from __future__ import annotations

import numpy as np

from assist.track import dense_track
from opticalflow.fields import ArrayFlow
from server.services.prelabels import keyframes_for, visibility_of


def test_keyframes_for_a_straight_line_are_its_two_ends() -> None:
    points = np.stack([np.linspace(5, 25, 11), np.linspace(3, 13, 11)], axis=1)
    keyframes = keyframes_for(points, np.ones(11, bool), "linear")
    assert [(k.t, k.kind) for k in keyframes] == [(0, "ENTER"), (10, "MOVE")]  # open: no EXIT
    keyframes = keyframes_for(points, np.ones(11, bool), "linear", query_t=4)
    assert [(k.t, k.kind) for k in keyframes] == [(0, "ENTER"), (4, "MOVE"), (10, "MOVE")]


def test_keyframes_reproduce_a_wiggly_track_with_occlusions_within_a_pixel() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(40)
    points = np.stack([20 + 10 * np.sin(t / 5), 15 + 0.3 * t], axis=1) + rng.normal(0, 0.2, (40, 2))
    occluded = np.zeros(40, bool)
    occluded[[0, 1, 17, 18, 19, 30]] = True  # visible: 2-16, 20-29 and the single frame 31
    occluded[32:] = True
    occluded[31] = False
    keyframes = keyframes_for(points, ~occluded, "linear")
    dense = dense_track(keyframes, 40, "linear")
    assert np.array_equal(dense.occluded, occluded)
    error = np.linalg.norm(dense.points - points, axis=1)[~occluded]
    assert error.max() <= 1.0
    assert len(keyframes) < (~occluded).sum()  # sparse: fewer keyframes than visible frames
    assert sum(k.kind == "ENTER" for k in keyframes) == 3


def test_keyframes_through_the_flow_need_only_the_ends_when_the_flow_is_the_motion() -> None:
    n, h, w = 12, 24, 32
    forward = np.zeros((n - 1, h, w, 2), np.float32)
    forward[..., 0] = 1.0  # everything moves 1 px right per frame
    flow = ArrayFlow(forward, -forward)
    points = np.stack([4.5 + np.arange(n), np.full(n, 10.5)], axis=1)
    keyframes = keyframes_for(points, np.ones(n, bool), "assist", flow)
    assert [k.t for k in keyframes] == [0]  # the flow carries it on to the last frame
    occluded = np.zeros(n, bool)
    occluded[-3:] = True
    keyframes = keyframes_for(points, ~occluded, "assist", flow)
    assert [(k.t, k.kind) for k in keyframes] == [(0, "ENTER"), (n - 4, "EXIT")]


def test_the_trackers_visibility_ignores_flickers_and_keeps_the_query_frame() -> None:
    occluded = np.array([1, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1, 1, 1, 1, 0, 1, 1, 1], bool)
    visible = visibility_of(occluded, query_t=8)
    # The one-frame occlusion at 5 is a flicker; the visible run at 3-4 joins 6-9; the lone
    # visible frame at 14 is dropped; leading and trailing occlusions stay.
    assert np.flatnonzero(visible).tolist() == list(range(3, 10))
    assert visibility_of(np.ones(6, bool), query_t=2).tolist() == [0, 0, 1, 0, 0, 0]
