"""The per-frame evidence of ``server.evidence`` and the score built on it: tiny cases with
known flow (a uniform translation, forward ``v``, backward ``-v``, over a textured frame),
then true and wrong tracks of a rendered scene with its DIS flow."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, shift

from opticalflow.engines import get_engine
from opticalflow.fields import ArrayFlow
from scenes.gentle import make_video
from server import evidence
from server.services.scores import APART, MODEL, score_revision, score_track

N, H, W = 30, 64, 64
V = np.array([1.0, 0.5])  # px per frame
SCALE = np.array([256.0 / W, 256.0 / H])


def translation(n: int = N, v: np.ndarray = V) -> ArrayFlow:
    forward = np.broadcast_to(v.astype(np.float32), (n - 1, H, W, 2)).copy()
    return ArrayFlow(forward, -forward)


def true_track(start: tuple[float, float] = (10.0, 12.0)) -> np.ndarray:
    return np.asarray(start) + np.arange(N)[:, None] * V


def frames_of(texture: np.ndarray, n: int = N) -> np.ndarray:
    """``texture`` (256x256) moved by ``V`` per frame, at 256x256 scale: the grey frames."""
    step = V * SCALE
    return np.stack([shift(texture, (t * step[1], t * step[0]), order=1) for t in range(n)])


def texture(seed: int = 0) -> np.ndarray:
    noise = np.random.default_rng(seed).random((256, 256))
    smooth = gaussian_filter(noise, 2.0)
    return ((smooth - smooth.min()) / np.ptp(smooth) * 255).astype(np.uint8)


def test_chains_follow_the_flow_both_ways_and_stop_at_the_image_edge() -> None:
    points = true_track()
    chains = evidence.chain_all(translation(), points, np.ones(N, bool), window=4)
    w = chains.window
    for k in range(-4, 5):
        s = np.arange(max(0, -k), min(N, N - k))
        assert chains.alive[s, w + k].all()
        np.testing.assert_allclose(chains.points[s, w + k], points[s] + k * V, atol=1e-9)
    near_edge = np.array([[W - 0.6, 30.0]] * N)  # one step right leaves the image
    edge = evidence.chain_all(translation(), near_edge, np.ones(N, bool), window=2)
    assert edge.alive[:-1, 2].all() and not edge.alive[:-1, 3].any()


def test_a_step_the_reverse_flow_does_not_undo_ends_the_chain() -> None:
    flow = translation()
    broken = ArrayFlow(flow.forward, flow.backward.copy())
    broken.backward[10] = 3.0  # frame 11 -> 10 disagrees with 10 -> 11 everywhere
    chains = evidence.chain_all(broken, true_track(), np.ones(N, bool), window=3)
    w = chains.window
    assert not chains.alive[10, w + 1] and not chains.alive[9, w + 2]  # forward across 10-11
    assert not chains.alive[11, w - 1]  # backward across it
    assert chains.alive[12, w + 1] and chains.alive[8, w + 1]


def test_the_offset_is_where_the_annotation_leaves_the_flow() -> None:
    points, occluded = true_track(), np.zeros(N, bool)
    drifted = points.copy()
    bump = np.sin(np.pi * np.arange(1, 12) / 12) ** 2 * 4.0  # up to 4 px: 16 px at 256
    drifted[10:21, 0] += bump
    chains = evidence.chain_all(translation(), drifted, ~occluded, evidence.WINDOW)
    offset, reach, chained = evidence.chain_offsets(chains, drifted, occluded, SCALE)
    assert (reach[5:25] >= 2).all()
    assert offset[15] > 10 and np.argmax(offset) in range(13, 18)
    assert np.nanmax(np.r_[offset[:8], offset[23:]]) < 2.0
    clean = evidence.chain_offsets(
        evidence.chain_all(translation(), points, ~occluded, 6), points, occluded, SCALE
    )
    assert np.nanmax(clean[0]) < 1e-6
    np.testing.assert_allclose(clean[2], points, atol=1e-9)


def test_a_stretch_on_another_point_is_measured_against_the_rest() -> None:
    """Frames 4-14 follow a point 3 px away (12 px at 256): they are the wrong ones, not
    the longer rest of the stretch, even where the chains into the rest come mostly from
    them; the frames on the other side of each cut, 3 and 15, get the cut's miss too (which
    piece is wrong can be a guess: the jump is between them)."""
    points, occluded = true_track(), np.zeros(N, bool)
    jumped = points.copy()
    jumped[4:15] += [3.0, 0.0]
    chains = evidence.chain_all(translation(), jumped, ~occluded, evidence.WINDOW)
    found = evidence.pieces(chains, jumped, occluded, SCALE)
    assert [(p[0], p[-1]) for p in found] == [(0, 3), (4, 14), (15, 29)]
    offset, _, _ = evidence.chain_offsets(chains, jumped, occluded, SCALE)
    np.testing.assert_allclose(offset[3:16], 12.0, atol=1e-6)
    assert np.nanmax(np.r_[offset[:3], offset[16:]]) < 1e-6


def test_an_enter_too_late_is_seen_by_the_flow_and_the_look() -> None:
    frames = frames_of(texture())
    points, occluded = true_track(), np.zeros(N, bool)
    occluded[:5] = True  # visible from frame 0, entered at 5
    chains = evidence.chain_all(translation(), points, ~occluded, evidence.WINDOW)
    seen = evidence.hidden_but_seen(chains, frames, points, occluded, SCALE, evidence.LOOK)
    assert (seen[:5] == 5).all() and not seen[5:].any()
    covered = frames.copy()
    covered[:5] = texture(seed=1)[None]  # something else is in front of it on 0-4
    hidden = evidence.hidden_but_seen(chains, covered, points, occluded, SCALE, evidence.LOOK)
    assert not hidden.any()


def test_the_score_lists_one_frame_per_problem_worst_first_and_stays_in_0_1() -> None:
    """A drift over frames 10-20 and an ``ENTER`` three frames late: both are listed, every
    listed frame is one of theirs, and no two listed frames are neighbours."""
    points, occluded = true_track(), np.zeros(N, bool)
    drifted = points.copy()
    drifted[10:21, 1] += np.sin(np.pi * np.arange(1, 12) / 12) ** 2 * 4.0
    occluded[:3] = True
    drifted[:3] = np.nan
    found = evidence.frame_evidence(translation(), frames_of(texture()), drifted, occluded, (W, H))
    result = score_track(found)
    assert 0.9 <= result["score"] <= 1.0
    listed = result["suspicious_frames"]
    assert set(listed) <= {0, 1, 2, *range(10, 21)}
    assert set(listed) & {0, 1, 2} and set(listed) & set(range(10, 21))
    assert all(abs(a - b) > APART for a, b in itertools.combinations(listed, 2))
    assert result["occlusion_disagreement"] == [0, 1, 2]  # visible from 0 in truth
    assert result["per_frame_distance"][:3] == [None] * 3
    assert result["per_frame_distance"][15] > 3.0
    good = score_track(evidence.frame_evidence(translation(), frames_of(texture()), points,
                                               np.zeros(N, bool), (W, H)))  # fmt: skip
    assert good["score"] < 0.05 and good["suspicious_frames"] == []


@pytest.fixture(scope="module")
def scene() -> tuple[np.ndarray, ArrayFlow, np.ndarray, np.ndarray]:
    """A gentle synthetic scene at 256x192 (not square: distances are measured at 256x256):
    its frames resized to 256x256 grey, its DIS flow, and true tracks with a long visible
    stretch."""
    video = make_video(3, 48, 192, 256)
    frames = video.frames
    engine = get_engine("dis-medium")
    forward = np.stack([engine.compute(a, b) for a, b in itertools.pairwise(frames)])
    backward = np.stack([engine.compute(b, a) for a, b in itertools.pairwise(frames)])
    grey = np.stack(
        [cv2.resize(cv2.cvtColor(f, cv2.COLOR_RGB2GRAY), (256, 256), interpolation=cv2.INTER_AREA)
         for f in frames]
    )  # fmt: skip
    truth = video.sample_tracks(64, np.random.default_rng(0))
    inside = (truth.points[..., 0] > 4) & (truth.points[..., 0] < 252)
    inside &= (truth.points[..., 1] > 4) & (truth.points[..., 1] < 188)
    keep = (~truth.occluded & inside).all(axis=1)
    return grey, ArrayFlow(forward, backward), truth.points[keep], truth.occluded[keep]


def dense(points: np.ndarray, occluded: np.ndarray) -> list:
    return [None if o else [float(x), float(y)] for (x, y), o in zip(points, occluded, strict=True)]


def test_on_a_synthetic_video_wrong_tracks_score_worse_than_right_ones(scene: tuple) -> None:
    """True tracks of a rendered scene with DIS flow score low; each with a drift (12 px at
    256x256 over frames 15-30), a jump onto a point 10 px away over frames 20-34, or an
    ``ENTER`` 6 frames late scores higher than every true one, with a frame of its mistake
    listed first or second."""
    grey, flow, points, occluded = scene
    assert len(points) >= 4
    scale = np.array([1.0, 256 / 192])
    right = [
        score_revision(grey, flow, dense(p, o), (256, 192))
        for p, o in zip(points, occluded, strict=True)
    ]
    assert max(r["score"] for r in right) < 0.5
    assert {r["model"] for r in right} == {MODEL}
    bump = np.sin(np.pi * np.arange(1, 17) / 17) ** 2
    for p, o in zip(points[:4], occluded[:4], strict=True):
        drift, jump, late = p.copy(), p.copy(), o.copy()
        drift[15:31] += bump[:, None] * np.array([12.0, 0.0]) / scale
        jump[20:35] += np.array([0.0, 10.0]) / scale
        late[:6] = True
        for wrong, hidden, frames in ((drift, o, range(18, 29)), (jump, o, range(20, 35)),
                                      (p, late, range(6))):  # fmt: skip
            result = score_revision(grey, flow, dense(wrong, hidden), (256, 192))
            assert result["score"] > max(r["score"] for r in right)
            assert set(result["suspicious_frames"][:2]) & set(frames), result


def test_without_stored_flow_the_score_makes_its_own_at_256(scene: tuple) -> None:
    grey, _, points, occluded = scene
    scale = np.array([1.0, 256 / 192])
    drift = points[0].copy()
    drift[15:31] += np.sin(np.pi * np.arange(1, 17) / 17)[:, None] ** 2 * [0.0, 12.0] / scale
    right = score_revision(grey, None, dense(points[0], occluded[0]), (256, 192))
    wrong = score_revision(grey, None, dense(drift, occluded[0]), (256, 192))
    assert right["model"] == wrong["model"] == f"{MODEL}@256"
    assert right["score"] < 0.5 < wrong["score"]
    assert wrong["suspicious_frames"][0] in range(18, 29)
    # Distances are in the video's pixels, the flow's point against the drift's peak (12 px
    # at 256x256, 9 px in this video's height): the chains from inside the bump see less.
    assert 4.0 < wrong["per_frame_distance"][23] < 9.0
