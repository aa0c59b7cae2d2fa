"""Where-to-click hints on hand-made flow: no doubt on consistent flow, the doubt summed from
the nearer click (computed by hand), and the proposed EXITs."""

from __future__ import annotations

import numpy as np

from assist.hints import click_hints, forward_backward_errors
from assist.keyframes import Keyframe
from opticalflow.fields import ArrayFlow

T, H, W = 40, 24, 32
MOTION = np.array([0.5, 0.25])


def _flow() -> ArrayFlow:
    forward = np.broadcast_to(MOTION, (T - 1, H, W, 2)).copy()
    return ArrayFlow(forward=forward, backward=-forward)


def _track(occluded_from: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    points = np.array([2.0, 3.0]) + np.arange(T)[:, None] * MOTION
    occluded = np.zeros(T, bool)
    if occluded_from is not None:
        occluded[occluded_from:] = True
        points[occluded_from:] = np.nan
    return points, occluded


def kf(t: int, kind: str = "MOVE") -> Keyframe:
    return Keyframe(t, 0.0, 0.0, kind)  # type: ignore[arg-type]


def test_consistent_flow_leaves_no_doubt_and_no_hint() -> None:
    points, occluded = _track()
    hints = click_hints(_flow(), points, occluded, [kf(0, "ENTER"), kf(T - 1, "EXIT")])
    assert hints.next_click is None and hints.exits == []
    assert hints.doubt == [0.0] * T


def test_doubt_is_summed_from_the_nearer_click() -> None:
    flow = _flow()
    flow.backward[10:13] += np.array([3.0, 4.0])  # 5 px of inconsistency on frames 10-12
    points, occluded = _track()
    errors = forward_backward_errors(flow, points, occluded)
    np.testing.assert_allclose(errors[10:13], 5.0)
    hints = click_hints(flow, points, occluded, [kf(0, "ENTER"), kf(30, "EXIT")])
    assert hints.doubt[9:15] == [0.0, 0.0, 5.0, 5.0, 0.0, 0.0]
    assert hints.next_click == 11 and hints.exits == []


def test_an_exit_is_proposed_where_the_flow_stops_agreeing_after_the_last_click() -> None:
    flow = _flow()
    flow.backward[20] += np.array([0.0, 4.0])
    points, occluded = _track()
    hints = click_hints(flow, points, occluded, [kf(0, "ENTER")])
    assert hints.exits == [20]
    assert hints.next_click == 21 and hints.doubt[21] == 4.0


def test_an_exit_is_proposed_where_the_point_left_the_image() -> None:
    points, occluded = _track(occluded_from=25)
    hints = click_hints(_flow(), points, occluded, [kf(0, "ENTER")])
    assert hints.exits == [24] and hints.doubt[25:] == [None] * (T - 25)
