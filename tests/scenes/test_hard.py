"""The hard scene set: deterministic, ground truth that matches the rendered (blurred, lit,
noisy, compressed) frames, occlusion in the stated range, points off the frame marked."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from scenes.codecs import CODECS, decode_video, round_trip
from scenes.hard import EVAL_SEEDS, TRAIN_SEED_BASE, HardVideo, make_video, split
from scenes.render import SyntheticVideo, write_video


@pytest.fixture(scope="module")
def compressed() -> HardVideo:
    """The model's size, every effect on, through H.264."""
    return make_video(2, n_frames=24, height=256, width=256, codec="h264")


@pytest.fixture(scope="module")
def long_video() -> HardVideo:
    """The annotator benchmark's size."""
    return make_video(0, n_frames=100, height=360, width=640)


def test_same_seed_same_video_other_seed_other_video() -> None:
    a = make_video(5, n_frames=4, height=64, width=96, codec="h264", occlusion=None)
    b = make_video(5, n_frames=4, height=64, width=96, codec="h264", occlusion=None)
    c = make_video(6, n_frames=4, height=64, width=96, codec="h264", occlusion=None)
    assert np.array_equal(a.frames, b.frames)
    ta = a.sample_tracks(20, np.random.default_rng(0))
    tb = b.sample_tracks(20, np.random.default_rng(0))
    assert np.array_equal(ta.points, tb.points) and np.array_equal(ta.occluded, tb.occluded)
    assert not np.array_equal(a.frames, c.frames)


def test_consumers_of_the_gentle_set_take_it(tmp_path) -> None:
    video = make_video(1, n_frames=3, height=64, width=64, occlusion=None)
    assert isinstance(video, SyntheticVideo)
    assert video.frames.shape == (3, 64, 64, 3) and video.frames.dtype == np.uint8
    assert np.array_equal(video.frame(1), video.frames[1])
    write_video(video, tmp_path / "v.mp4")
    assert decode_video(tmp_path / "v.mp4").shape == (3, 64, 64, 3)
    with pytest.raises(TypeError):
        make_video(1, n_frames=3, colour="red")


def test_seed_split_is_disjoint() -> None:
    assert split(EVAL_SEEDS[0]) == split(EVAL_SEEDS[-1]) == "eval"
    assert split(1_500_000) == "validation"
    assert split(TRAIN_SEED_BASE) == split(TRAIN_SEED_BASE + 10**8) == "train"
    with pytest.raises(ValueError):
        split(TRAIN_SEED_BASE - 1)


def test_a_point_shows_its_own_texture_in_every_frame_it_is_visible() -> None:
    """Without blur, lighting, noise or codec, the colour rendered at a visible true point is
    the colour of its layer's texture at the point's texture coordinates."""
    video = make_video(4, n_frames=12, height=128, width=128, shutter=0.0, lighting=0.0,
                       noise=0.0, occlusion=None)  # fmt: skip
    truth = video.sample_tracks(60, np.random.default_rng(1))
    frames = video.frames.astype(np.float32)
    errors = []
    for n in range(len(truth.queries)):
        layer = video.layers[truth.layers[n]]
        t0 = int(truth.queries[n, 0])
        uv = layer.to_texture(truth.queries[n, 1:], t0)
        expected = cv2.getRectSubPix(layer.texture, (1, 1), tuple(uv - 0.5))[0, 0]
        for t in np.flatnonzero(~truth.occluded[n]):
            seen = cv2.getRectSubPix(frames[t], (1, 1),
                                     tuple(truth.points[n, t] - 0.5))[0, 0]  # fmt: skip
            errors.append(np.abs(seen - expected).max())
    # Bilinear sampling of a textured image at a point between pixel centres is not the
    # texture's value there, so colours differ by a few grey levels (tens near edges); the
    # truth moved by half a pixel gives a median of ~6.7 and ~54 % within 8.
    errors = np.array(errors)
    assert np.median(errors) < 4.5 and np.mean(errors < 8) > 0.65


def _match_offset(a: np.ndarray, pa: np.ndarray, b: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """The integer offset in -2..2 px (x, y) where the 15x15 patch of ``b`` around ``pb``
    plus it best matches (least squared difference) the patch of ``a`` around ``pa``."""
    ref = cv2.getRectSubPix(a, (15, 15), tuple(pa - 0.5))
    best, where = np.inf, np.zeros(2)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            patch = cv2.getRectSubPix(b, (15, 15), tuple(pb + (dx, dy) - 0.5))
            cost = float(((patch - ref) ** 2).sum())
            if cost < best:
                best, where = cost, np.array([dx, dy])
    return where


def test_true_motion_is_the_motion_in_the_compressed_frames(compressed: HardVideo) -> None:
    """Block matching between consecutive decoded frames (blur, shake, lighting, noise and
    H.264 included) finds each visible point where the ground truth says it went."""
    truth = compressed.sample_tracks(80, np.random.default_rng(3))
    grey = compressed.frames.astype(np.float32).mean(axis=3)
    labels = {t: compressed.label_map(t) for t in range(compressed.n_frames)}
    offsets, moves = [], []
    for n in range(len(truth.queries)):
        for t in range(0, compressed.n_frames - 1, 3):
            if truth.occluded[n, t] or truth.occluded[n, t + 1]:
                continue
            p, q = truth.points[n, t], truth.points[n, t + 1]
            whole = True  # the patch shows only the point's layer in both frames
            for tt, xy in ((t, p), (t + 1, q)):
                c, r = np.floor(xy).astype(int)
                window = labels[tt][max(r - 9, 0) : r + 10, max(c - 9, 0) : c + 10]
                whole &= window.shape == (19, 19) and bool((window == truth.layers[n]).all())
            if whole:
                offsets.append(_match_offset(grey[t], p, grey[t + 1], q))
                moves.append(np.linalg.norm(q - p))
    offsets = np.array(offsets)
    assert len(offsets) > 100
    assert np.median(moves) > 2  # the scene really moves
    assert np.mean((offsets == 0).all(axis=1)) > 0.85


def test_occluded_points_are_covered_and_visible_ones_are_on_top(long_video: HardVideo) -> None:
    truth = long_video.sample_tracks(80, np.random.default_rng(4))
    h, w = long_video.height, long_video.width
    agree, total, covered, hidden = 0, 0, 0, 0
    for t in range(0, long_video.n_frames, 7):
        labels = long_video.label_map(t)
        xy = truth.points[:, t]
        inside = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
        c, r = np.floor(xy[inside]).astype(int).T
        top = labels[r, c]
        seen = ~truth.occluded[inside, t]
        agree += int((top[seen] == truth.layers[inside][seen]).sum())
        total += int(seen.sum())
        covered += int((top[~seen] > truth.layers[inside][~seen]).sum())
        hidden += int((~seen).sum())
    assert agree / total > 0.97
    assert hidden > 20 and covered / hidden > 0.95


def test_points_leaving_the_frame_are_occluded_and_some_come_back(long_video: HardVideo) -> None:
    truth = long_video.sample_tracks(120, np.random.default_rng(5))
    x, y = truth.points[..., 0], truth.points[..., 1]
    outside = (x < 0) | (x >= long_video.width) | (y < 0) | (y >= long_video.height)
    assert outside.any()
    assert truth.occluded[outside].all()
    came_back = 0
    for row in outside:
        frames = np.flatnonzero(row)
        if len(frames) and (~row[: frames[0]]).any() and (~row[frames[-1] :]).any():
            came_back += 1
    assert came_back >= 3


@pytest.mark.parametrize(
    ("seed", "n_frames", "height", "width"),
    [(0, 24, 256, 256), (1, 24, 256, 256), (3, 24, 256, 256), (1, 100, 360, 640)],
)
def test_occluded_share_is_in_the_stated_range(
    seed: int, n_frames: int, height: int, width: int
) -> None:
    video = make_video(seed, n_frames, height, width)
    truth = video.sample_tracks(512, np.random.default_rng(seed))
    assert 0.15 <= truth.occluded.mean() <= 0.26


def test_the_camera_pans_fast_and_shakes(long_video: HardVideo) -> None:
    truth = long_video.sample_tracks(60, np.random.default_rng(6), object_fraction=0.0)
    step = np.linalg.norm(np.diff(truth.points, axis=1), axis=2) * 256 / 360
    assert 6 < np.percentile(step, 99) < 14  # up to ~10 px per frame at 256 px
    accel = np.linalg.norm(np.diff(truth.points, 2, axis=1), axis=2) * 256 / 360
    assert np.median(accel) > 1.0  # shake: the motion changes every frame


@pytest.mark.parametrize("codec", sorted(CODECS))
def test_codecs_round_trip_close_to_the_source(codec: str) -> None:
    frames = make_video(7, n_frames=6, height=64, width=96, occlusion=None).frames
    decoded = round_trip(frames, codec)
    assert decoded.shape == frames.shape
    mse = np.mean((decoded.astype(float) - frames) ** 2)
    assert 0 < mse and 10 * np.log10(255**2 / mse) > 25


def test_motion_blur_smears_the_frames_and_keeps_the_truth_at_mid_exposure() -> None:
    options = dict(n_frames=6, height=96, width=96, lighting=0.0, noise=0.0, occlusion=None)
    sharp = make_video(8, shutter=0.0, **options)
    blurred = make_video(8, shutter=0.75, **options)
    queries = np.array([[3, 20.5, 30.5], [2, 70.25, 50.75], [5, 48.0, 12.0]])
    for a, b in zip(sharp.tracks(queries), blurred.tracks(queries), strict=True):
        assert np.array_equal(a, b)

    def detail(frames: np.ndarray) -> float:
        grey = frames.astype(np.float32).mean(axis=3)
        return float(np.mean([cv2.Laplacian(g, cv2.CV_32F).var() for g in grey]))

    assert detail(blurred.frames) < 0.8 * detail(sharp.frames)
    with pytest.raises(ValueError):
        make_video(8, shutter=1.0, **options)
