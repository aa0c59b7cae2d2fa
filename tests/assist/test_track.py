"""Keyframes -> dense track: every rule of ``assist.track``, with and without flow."""

from __future__ import annotations

import math
import os
import sys
import threading

import numpy as np
import pytest

from assist.keyframes import Keyframe, parse_keyframes
from assist.shortest_path import solve
from assist.track import (
    BACKGROUND_NICE,
    GapCache,
    Limits,
    _bilinear,
    dense_track,
    interpolate_gap,
    propagate,
)
from opticalflow.engines import compute_video_flow, get_engine
from opticalflow.fields import ArrayFlow
from scenes.gentle import make_translation_video

W, H, T = 40, 30, 30


def kf(t: int, x: float, y: float, kind: str = "MOVE") -> dict:
    return {"t": t, "x": x, "y": y, "kind": kind}


def keys(*raw: dict) -> list[Keyframe]:
    return parse_keyframes(raw, T, W, H)


def uniform_flow(dx: float, dy: float, n_pairs: int = T - 1) -> ArrayFlow:
    forward = np.broadcast_to(np.float32([dx, dy]), (n_pairs, H, W, 2)).copy()
    return ArrayFlow(forward=forward, backward=-forward)


def test_occlusion_rules_one_frame_and_reopened_segments() -> None:
    track = dense_track(
        keys(
            kf(2, 5, 5, "ENTER"),
            kf(4, 7, 9, "EXIT"),
            kf(8, 10, 10, "ENTER"),
            kf(8, 10, 10, "EXIT"),
            kf(12, 1, 2, "ENTER"),
        ),
        T,
        "linear",
    )
    expect_visible = np.zeros(T, bool)
    expect_visible[[2, 3, 4, 8]] = True
    expect_visible[12:] = True
    np.testing.assert_array_equal(~track.occluded, expect_visible)
    assert np.isnan(track.points[track.occluded]).all()
    np.testing.assert_allclose(track.points[2:5], [[5, 5], [6, 7], [7, 9]])
    np.testing.assert_allclose(track.points[8], [10, 10])  # one-frame segment: its click
    np.testing.assert_allclose(track.points[12:], [[1, 2]] * (T - 12))  # no flow: held
    assert track.method == "linear" and track.note is None


def test_without_flow_every_mode_is_linear_and_says_so() -> None:
    for mode in ("assist", "paper"):
        track = dense_track(keys(kf(0, 1, 1, "ENTER"), kf(20, 21, 11, "EXIT")), T, mode)
        assert track.method == "linear" and "not available" in (track.note or "")
        np.testing.assert_allclose(track.points[10], [11, 6])


@pytest.mark.parametrize("mode", ["assist", "paper"])
def test_flow_modes_follow_the_flow_and_keep_exact_clicks(mode: str) -> None:
    # Flow of 1 px/frame to the right; clicks 20 frames apart that agree with it except for a
    # 3 px vertical offset at the end. Linear spreads the offset; the flow path follows the
    # flow and keeps the clicks' exact sub-pixel positions on their own frames.
    flow = uniform_flow(1.0, 0.0)
    kfs = keys(kf(0, 5.3, 10.7, "ENTER"), kf(20, 25.3, 10.7, "EXIT"))
    track = dense_track(kfs, T, mode, flow)
    assert track.method == mode and track.note is None
    np.testing.assert_allclose(track.points[[0, 20]], [[5.3, 10.7], [25.3, 10.7]])
    inner = track.points[1:20]
    expected = np.stack([5.3 + np.arange(1, 20), np.full(19, 10.7)], axis=1)
    if mode == "paper":  # integer pixels at their centres
        np.testing.assert_allclose(inner, np.floor(expected) + 0.5)
    else:
        np.testing.assert_allclose(inner, expected, atol=1e-6)


def test_paper_mode_is_the_exact_solver_at_pixel_centres() -> None:
    rng = np.random.default_rng(3)
    forward = rng.normal(0.5, 1.0, (T - 1, H, W, 2)).astype(np.float32)
    flow = ArrayFlow(forward=forward, backward=-forward)
    a, b = Keyframe(3, 7.9, 4.2, "ENTER"), Keyframe(12, 15.0, 9.99, "EXIT")
    path, _ = solve(forward, (3, 7, 4), (12, 15, 9))
    out, note = interpolate_gap(a, b, "paper", flow)
    assert note is None
    np.testing.assert_allclose(out[1:-1], path[1:-1] + 0.5)
    np.testing.assert_allclose(out[[0, -1]], [[7.9, 4.2], [15.0, 9.99]])


def test_clicks_outside_the_pixel_grid_are_clamped() -> None:
    flow = uniform_flow(0.0, 0.0)
    out, _ = interpolate_gap(
        Keyframe(0, W, H, "ENTER"), Keyframe(6, 0.0, 0.0, "EXIT"), "paper", flow
    )
    assert out.shape == (7, 2) and np.all((out[1:-1] >= 0.5) & (out[1:-1] <= W - 0.5))


def test_gaps_under_five_frames_are_linear_whatever_the_mode() -> None:
    flow = uniform_flow(3.0, 0.0)
    for mode in ("assist", "paper"):
        track = dense_track(keys(kf(0, 5, 5, "ENTER"), kf(4, 9, 13, "EXIT")), T, mode, flow)
        np.testing.assert_allclose(track.points[:5], [[5, 5], [6, 7], [7, 9], [8, 11], [9, 13]])
    linear = dense_track(keys(kf(0, 5, 5, "ENTER"), kf(20, 5, 5, "EXIT")), T, "linear", flow)
    np.testing.assert_allclose(linear.points[:21], [[5, 5]] * 21)


def test_imported_tracks_ignore_flow() -> None:
    flow = uniform_flow(1.0, 0.0)
    track = dense_track(keys(kf(0, 5, 5, "ENTER"), kf(10, 5, 5, "EXIT")), T, "imported", flow)
    assert track.method == "linear" and track.note is None
    np.testing.assert_allclose(track.points[:11], [[5, 5]] * 11)


def test_open_segment_propagates_and_is_occluded_outside_the_frame() -> None:
    # 1.5 px/frame to the right from x = 30.2 at t = 10: inside until x < 40 (t = 16: 39.2),
    # outside from t = 17 on (x = 40.7), where it stays (nearest-pixel flow keeps pushing).
    flow = uniform_flow(1.5, -0.25)
    track = dense_track(keys(kf(10, 30.2, 20.0, "ENTER")), T, "assist", flow)
    t = np.arange(10, 17)
    np.testing.assert_allclose(
        track.points[10:17], np.stack([30.2 + 1.5 * (t - 10), 20 - 0.25 * (t - 10)], axis=1)
    )
    assert not track.occluded[10:17].any() and track.occluded[17:].all()
    assert track.occluded[:10].all() and np.isnan(track.points[17:]).all()


def test_propagation_samples_flow_bilinearly_and_returns_inside() -> None:
    forward = np.zeros((4, H, W, 2), np.float32)
    forward[0, 5, 5] = (2.0, 0.0)  # pixel centre (5.5, 5.5); its neighbours have zero flow
    from_half = propagate(ArrayFlow(forward, -forward), (5.75, 5.5), 0, 1)  # 1/4 to col 6
    np.testing.assert_allclose(from_half[1], [5.75 + 1.5, 5.5])
    forward[:] = (-3.0, 0.0)
    forward[1:] = (3.0, 0.0)  # leaves to the left, then comes back
    path = propagate(ArrayFlow(forward, -forward), (1.0, 10.0), 0, 3)
    np.testing.assert_allclose(path[:, 0], [1.0, -2.0, 1.0, 4.0])
    flow = ArrayFlow(
        forward=np.concatenate([forward, np.zeros((T - 5, H, W, 2), np.float32)]),
        backward=np.zeros((T - 1, H, W, 2), np.float32),
    )
    track = dense_track(keys(kf(0, 1.0, 10.0, "ENTER")), T, "paper", flow)
    assert list(track.occluded[:4]) == [False, True, False, False]


def test_propagation_in_plain_floats_is_the_bilinear_sampler_bit_for_bit() -> None:
    # propagate() steps in Python floats; the reference steps with _bilinear (numpy, the
    # sampler refine uses). Same operations in the same order: the very same numbers,
    # inside, on and beyond every edge, and on frames one or two pixels wide or high.
    def reference(forward: np.ndarray, start: tuple[float, float], t1: int) -> np.ndarray:
        height, width = forward.shape[1:3]
        out = np.empty((t1 + 1, 2))
        out[0] = start
        for t in range(t1):
            x, y = out[t]
            c0 = min(max(math.floor(x - 0.5), 0), max(width - 2, 0))
            r0 = min(max(math.floor(y - 0.5), 0), max(height - 2, 0))
            window = np.asarray(forward[t, r0 : r0 + 2, c0 : c0 + 2], np.float64)
            out[t + 1] = out[t] + _bilinear(window[None], out[t : t + 1], r0, c0)[0][0]
        return out

    rng = np.random.default_rng(7)
    for trial in range(200):
        n, height, width = rng.integers(1, 12), rng.integers(1, 9), rng.integers(1, 9)
        scale = rng.choice([0.3, 2.0, 6.0])
        forward = rng.normal(0, scale, (n, height, width, 2)).astype(np.float32)
        start = (rng.uniform(-3, width + 3), rng.uniform(-3, height + 3))
        if trial % 4 == 0:  # on pixel centres and edges exactly
            start = (rng.integers(0, width + 1) + 0.5 * rng.integers(0, 2), 0.5 * height)
        path = propagate(ArrayFlow(forward, -forward), start, 0, n)
        assert np.array_equal(path, reference(forward, start, n))


def _occluder_flow(n: int) -> ArrayFlow:
    """A static point; an occluder moving right at 3 px/frame covers it on frames 5-8, where
    the frame-by-frame flow carries it away (and the backward flow does not bring it back);
    the flow between frames 4 apart (the skip) sees the point again."""
    forward = np.zeros((n - 1, H, W, 2), np.float32)
    backward = np.zeros_like(forward)
    forward[4:8, 5:15, 5:15] = (3.0, 0.0)
    backward[4:8] = (0.5, 0.0)  # points where the occluder lands do not lead back
    skip = np.zeros((n - 4, H, W, 2), np.float32)
    return ArrayFlow(forward, backward, {4: (skip, skip)})


def test_after_a_lone_enter_the_point_steps_over_an_occluder_along_the_skips() -> None:
    # Along the skip the track holds still where the frame-by-frame chain is dragged off.
    n = 16
    with_skips = _occluder_flow(n)
    no_skips = ArrayFlow(with_skips.forward, with_skips.backward)
    enter = keys(kf(0, 10.0, 10.0, "ENTER"))
    dragged = dense_track(enter, n, "assist", no_skips).points
    held = dense_track(enter, n, "assist", with_skips).points
    assert np.abs(dragged[8:] - [10.0, 10.0]).max() > 5
    np.testing.assert_allclose(held[8:], [[10.0, 10.0]] * (n - 8))
    np.testing.assert_allclose(held[:5], [[10.0, 10.0]] * 5)


def test_past_the_skip_chains_reach_the_point_follows_the_forward_flow_alone(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import assist.track

    n = 16
    flow = _occluder_flow(n)
    chained = propagate(flow, (10.0, 10.0), 0, n - 1)
    np.testing.assert_allclose(chained[8:], [[10.0, 10.0]] * (n - 8))
    monkeypatch.setattr(assist.track, "SKIP_CHAIN_FRAMES", 2)
    plain = propagate(ArrayFlow(flow.forward, flow.backward), (10.0, 10.0), 0, n - 1)
    near = propagate(flow, (10.0, 10.0), 0, n - 1)
    np.testing.assert_array_equal(near, plain)  # the skip of 4 never fits in 2 frames
    assert np.abs(near[8:] - [10.0, 10.0]).max() > 5  # dragged off by the occluder
    monkeypatch.setattr(assist.track, "SKIP_CHAIN_FRAMES", 9)  # chained up to frame 9
    np.testing.assert_array_equal(propagate(flow, (10.0, 10.0), 0, n - 1), chained)


def test_assist_is_sub_pixel_on_real_flow() -> None:
    # A textured plane translating at a sub-pixel velocity, flow from the default engine: the
    # paper's integer path is off by up to half a pixel per axis, the refinement is not.
    video = make_translation_video(0, 25, 48, 64, velocity=(0.7, -0.3), noise_sigma=1.0)

    class Sink:
        n_pairs, intervals = 24, (1,)

        def __init__(self) -> None:
            self.flow = {d: np.zeros((24, 48, 64, 2), np.float32) for d in ("forward", "backward")}

        def write(self, direction: str, i: int, f: np.ndarray, interval: int = 1) -> int:
            self.flow[direction][i] = f
            return 0

        def mark_complete(self) -> None: ...

    sink = Sink()
    compute_video_flow(video.iter_frames(), get_engine(), sink)
    flow = ArrayFlow(sink.flow["forward"], sink.flow["backward"])
    truth, _ = video.tracks(np.array([[0, 20.3, 30.6]]))
    a, b = truth[0, 0], truth[0, 24]
    kfs = parse_keyframes([kf(0, *a, "ENTER"), kf(24, *b, "EXIT")], 25, 64, 48)
    error = {
        mode: np.abs(dense_track(kfs, 25, mode, flow).points[:25] - truth[0]).max()
        for mode in ("assist", "paper")
    }
    assert error["assist"] < 0.3 and error["assist"] < error["paper"], error


def test_a_gap_whose_search_is_too_large_follows_the_band_and_says_so() -> None:
    flow = uniform_flow(0.0, 0.0)
    a, b = Keyframe(0, 2.0, 2.0, "ENTER"), Keyframe(20, 38.0, 28.0, "EXIT")
    out, note = interpolate_gap(a, b, "assist", flow, max_seconds=0.0)
    assert out.shape == (21, 2) and note is not None and "frames 0-20" in note
    np.testing.assert_allclose(out[[0, -1]], [[2.0, 2.0], [38.0, 28.0]])
    track = dense_track(keys(kf(0, 2, 2, "ENTER"), kf(20, 38, 28, "EXIT")), T, "assist", flow)
    assert track.note is None  # this small search ends well within the default time


class CountingFlow:
    """A real flow array that counts the frames read from it."""

    def __init__(self, forward: np.ndarray) -> None:
        self.array, self.reads = forward, 0
        self.shape = forward.shape

    def __getitem__(self, key: object) -> np.ndarray:
        self.reads += 1
        return self.array[key]


def test_gap_cache_resolves_only_the_gaps_whose_keyframes_changed() -> None:
    rng = np.random.default_rng(5)
    forward = CountingFlow(rng.normal(0.3, 0.5, (T - 1, H, W, 2)).astype(np.float32))
    flow = ArrayFlow(forward=forward, backward=-forward.array)  # type: ignore[arg-type]
    cache = GapCache(max_gaps=8)
    first = [kf(0, 5, 5, "ENTER"), kf(10, 9, 8), kf(20, 14, 12), kf(29, 20, 15, "EXIT")]
    track = dense_track(keys(*first), T, "paper", flow, cache=cache, flow_key="v1")
    solved_once = forward.reads
    again = dense_track(keys(*first), T, "paper", flow, cache=cache, flow_key="v1")
    assert forward.reads == solved_once  # every gap came from the cache
    np.testing.assert_array_equal(again.points, track.points)
    moved = [*first[:2], kf(20, 15, 13), first[3]]
    fresh = dense_track(keys(*moved), T, "paper", flow)
    reads_before = forward.reads
    cached = dense_track(keys(*moved), T, "paper", flow, cache=cache, flow_key="v1")
    np.testing.assert_array_equal(cached.points, fresh.points)
    reads_for_two_gaps = forward.reads - reads_before
    assert 0 < reads_for_two_gaps < solved_once  # the first gap was not solved again
    dense_track(keys(*first), T, "paper", flow, cache=cache, flow_key="v2")  # another flow
    assert forward.reads > reads_before + reads_for_two_gaps


def test_points_json_refuses_a_visible_frame_without_a_position() -> None:
    track = dense_track(keys(kf(0, 5, 5, "ENTER"), kf(9, 8, 8, "EXIT")), T, "linear")
    assert track.points_json()[0] == [5.0, 5.0] and track.points_json()[10] is None
    track.points[4] = np.nan
    with pytest.raises(ValueError, match=r"\[4\]"):
        track.points_json()


def test_a_gap_cut_off_is_kept_and_finished_in_the_background(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import assist.track

    flow = uniform_flow(0.0, 0.0)
    raw = keys(kf(0, 2, 2, "ENTER"), kf(20, 38, 28, "EXIT"))
    exact = dense_track(raw, T, "paper", flow)
    assert exact.note is None
    cache = GapCache()
    monkeypatch.setattr(assist.track, "MAX_SOLVE_SECONDS", 0.0)  # every save's search is cut
    monkeypatch.setattr(assist.track, "FINISH_SECONDS", 0.0)
    cut = dense_track(raw, T, "paper", flow, cache=cache, flow_key="v")
    assert "cut off" in (cut.note or "") and "the full search goes on" in cut.note
    assert not np.array_equal(cut.points, exact.points)
    assert cache.wait_idle(timeout=30)
    # The background search was cut too (FINISH_SECONDS 0): its answer is kept, and says so.
    again = dense_track(raw, T, "paper", flow, cache=cache, flow_key="v")
    assert "cut off" in (again.note or "") and "goes on" not in again.note
    monkeypatch.setattr(assist.track, "FINISH_SECONDS", 30.0)
    fresh = GapCache()
    dense_track(raw, T, "paper", flow, cache=fresh, flow_key="v")
    assert fresh.wait_idle(timeout=30)
    finished = dense_track(raw, T, "paper", flow, cache=fresh, flow_key="v")
    assert finished.note is None  # the next save gets the exact path from the cache at once
    np.testing.assert_array_equal(finished.points, exact.points)
    refined = dense_track(raw, T, "assist", flow, cache=fresh, flow_key="v")
    assert refined.method == "assist" and not np.array_equal(refined.points, exact.points)


def test_without_room_for_a_background_search_a_cut_gap_is_searched_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import assist.track

    flow = uniform_flow(0.0, 0.0)
    raw = keys(kf(0, 2, 2, "ENTER"), kf(20, 38, 28, "EXIT"))
    cache = GapCache(max_pending=0)
    monkeypatch.setattr(assist.track, "MAX_SOLVE_SECONDS", 0.0)
    cut = dense_track(raw, T, "paper", flow, cache=cache, flow_key="v")
    assert "cut off" in (cut.note or "") and "goes on" not in cut.note
    monkeypatch.undo()
    assert dense_track(raw, T, "paper", flow, cache=cache, flow_key="v").note is None


def test_a_straight_line_for_want_of_time_is_followed_up_in_the_background() -> None:
    flow = uniform_flow(0.5, 0.25)
    gap = keys(kf(0, 5, 5, "ENTER"), kf(20, 15, 10, "MOVE"))
    cache = GapCache()
    hurried = dense_track(gap, T, "paper", flow, cache=cache, flow_key="v",
                          limits=Limits(seconds=0.0))  # fmt: skip
    assert "save again" in (hurried.note or "") and "goes on" in hurried.note
    assert cache.wait_idle(timeout=30)
    later = dense_track(gap, T, "paper", flow, cache=cache, flow_key="v",
                        limits=Limits(seconds=0.0))  # fmt: skip
    assert later.note is None
    np.testing.assert_array_equal(later.points, dense_track(gap, T, "paper", flow).points)


def test_limits_bound_long_gaps_propagation_and_time() -> None:
    flow = uniform_flow(0.5, 0.25)
    gap = keys(kf(0, 5, 5, "ENTER"), kf(20, 15, 10, "MOVE"))
    capped = dense_track(gap, T, "assist", flow, limits=Limits(max_gap=19, max_propagate=4))
    np.testing.assert_allclose(capped.points[10], [10, 7.5])  # a straight line
    assert "more than 19 frames apart" in (capped.note or "")
    # The propagation after frame 20 follows the flow for 4 frames, then holds.
    np.testing.assert_allclose(capped.points[21:25], [[15 + 0.5 * k, 10 + 0.25 * k] for k in
                                                      range(1, 5)])  # fmt: skip
    np.testing.assert_allclose(capped.points[25:], [[17, 11]] * (T - 25))
    assert not capped.occluded[20:].any() and "after frame 24 the point stays" in capped.note
    uncapped = dense_track(gap, T, "assist", flow)
    assert uncapped.note is None
    np.testing.assert_allclose(uncapped.points[-1], [15 + 0.5 * 9, 10 + 0.25 * 9])
    # With no time left, every flow gap that is not cached is a straight line, and says so
    # (and, with no background search, is solved on the next save).
    cache = GapCache(max_pending=0)
    hurried = dense_track(gap, T, "paper", flow, cache=cache, flow_key="v",
                          limits=Limits(seconds=0.0))  # fmt: skip
    assert "save again" in (hurried.note or "")
    np.testing.assert_allclose(hurried.points[10], [10, 7.5])
    again = dense_track(gap, T, "paper", flow, cache=cache, flow_key="v")
    assert again.note is None and not np.allclose(again.points[10], [10, 7.5])


def _dense_refine(flow: ArrayFlow, guide: np.ndarray, t0: int) -> np.ndarray:
    """The refinement written out with a dense Jacobian and normal matrix, for images no
    larger than one refinement window (where both read the same flow)."""
    from assist.track import REFINE_DAMPING, REFINE_ITERATIONS, _bilinear, _fb_weights

    n = len(guide)
    fwd = np.asarray(flow.forward[t0 : t0 + n - 1], np.float64)
    bwd = np.asarray(flow.backward[t0 : t0 + n - 1], np.float64)
    x, steps, eye = guide.astype(np.float64).copy(), np.arange(n - 1), np.eye(2)
    height, width = fwd.shape[1:3]
    for _ in range(REFINE_ITERATIONS):
        f, df = _bilinear(fwd, x[:-1])
        g, dg = _bilinear(bwd, x[1:])
        # Each pair's two residuals weighted by its forward-backward confidence w (fixed
        # within a step): rows of the Jacobian and the residual scaled by sqrt(w).
        root_w = np.sqrt(np.tile(_fb_weights(f, x, bwd, np.zeros(n), np.zeros(n)), 2))
        res = np.concatenate([x[1:] - x[:-1] - f, x[:-1] - x[1:] - g]) * root_w[:, None]
        jac = np.zeros((2 * (n - 1), 2, n, 2))
        jac[steps, :, steps + 1] = eye
        jac[steps, :, steps] = -(eye + df)
        jac[n - 1 + steps, :, steps] = eye
        jac[n - 1 + steps, :, steps + 1] = -(eye + dg)
        jac *= root_w[:, None, None, None]
        j = jac[:, :, 1 : n - 1, :].reshape(4 * (n - 1), 2 * (n - 2))
        normal = j.T @ j + REFINE_DAMPING * np.eye(2 * (n - 2))
        delta = np.linalg.solve(normal, -(j.T @ res.reshape(-1))).reshape(n - 2, 2)
        x[1 : n - 1] = np.clip(x[1 : n - 1] + delta, 0, [width, height])
        if np.abs(delta).max() < 1e-3:
            break
    return x


def test_refine_solves_the_normal_equations_exactly_in_linear_memory() -> None:
    import tracemalloc

    from assist.track import REFINE_MARGIN, refine

    rng = np.random.default_rng(7)
    side = 2 * REFINE_MARGIN + 2
    for _ in range(40):
        n = int(rng.integers(3, 30))
        drift = rng.normal(size=2) * 0.3
        smooth = rng.normal(size=(n, 4, 4, 2)) * 0.4
        forward = np.stack([np.kron(f, np.ones((side // 4 + 1,) * 2 + (1,)))[:side, :side]
                            for f in smooth]).astype(np.float32) + drift  # fmt: skip
        flow = ArrayFlow(forward, (-forward + rng.normal(size=forward.shape) * 0.05).astype(
            np.float32))  # fmt: skip
        guide = np.clip(side / 2 + np.cumsum(rng.normal(size=(n, 2)), axis=0), 0.5, side - 0.5)
        np.testing.assert_allclose(refine(flow, guide, 0), _dense_refine(flow, guide, 0),
                                   atol=1e-8)  # fmt: skip
    # A 5,000-frame gap: the dense normal matrix alone would be 800 MB.
    n = 5000
    long_flow = ArrayFlow(
        np.full((n, 64, 64, 2), 0.01, np.float32), np.full((n, 64, 64, 2), -0.01, np.float32)
    )
    guide = np.column_stack([np.linspace(10, 50, n), np.full(n, 30.5)])
    tracemalloc.start()
    refined = refine(long_flow, guide, 0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert refined.shape == (n, 2) and peak < 100 * 2**20, peak


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_the_background_search_runs_at_a_lower_priority_than_the_saves() -> None:
    cache, seen = GapCache(), {}
    started_at = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    def search() -> tuple[np.ndarray, None]:
        seen["nice"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        return np.zeros((1, 2)), None

    assert cache.finish_later("gap", (np.zeros((1, 2)), "cut"), search)
    assert cache.wait_idle(timeout=30)
    assert seen["nice"] == min(19, started_at + BACKGROUND_NICE)
    assert cache.get("gap")[1] is None  # the search's answer replaced the cut one
