"""Synthetic videos: the rendered pixels sit where the ground truth says, occlusion agrees with
what is drawn, and everything is reproducible from the seed."""

from __future__ import annotations

import av
import numpy as np
import pytest

from scenes.gentle import make_translation_video, make_video
from scenes.render import Layer, SyntheticVideo, Warp, write_video

SIGMA = 1.2  # px, the dots of the rendering test


@pytest.fixture(scope="module")
def video() -> SyntheticVideo:
    return make_video(7, n_frames=40, height=128, width=160)


def _dot_video(seed: int, warp: bool) -> tuple[SyntheticVideo, np.ndarray]:
    """A random scene's non-rigid sprite, recoloured black with four Gaussian dots, on a black
    background moved by the scene's camera; without its smooth warp unless ``warp``.
    Returns the video and the dots' texture coordinates."""
    scene = make_video(seed, n_frames=30, height=256, width=256, exiting_objects=0)
    # make_video makes every other sprite non-rigid; use one that has a warp.
    sprite = next(layer for layer in scene.layers[1:] if layer.warp is not None)
    side = sprite.texture.shape[0]
    ticks = np.array([0.3, 0.7]) * side
    dots = np.stack(np.meshgrid(ticks, ticks), axis=-1).reshape(-1, 2)
    yy, xx = np.mgrid[0:side, 0:side] + 0.5
    image = np.zeros((side, side), np.float32)
    for u, v in dots:
        image += 250 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * SIGMA**2))
    layers = [
        Layer(np.zeros((8, 8, 3), np.float32), None, scene.layers[0].homographies),
        Layer(
            np.repeat(image[..., None], 3, axis=2),
            np.ones((side, side), np.float32),
            sprite.homographies,
            sprite.warp if warp else None,
        ),
    ]
    return SyntheticVideo(layers, scene.height, scene.width), dots


@pytest.mark.parametrize(
    ("seed", "warp", "bound"),
    # Homographies alone: only OpenCV's 1/32 px sampling grid remains (<= 0.022 px per axis).
    # With the warp the centroid of a curved dot also drifts from its centre's image a little.
    [(3, False, 0.05), (11, False, 0.05), (3, True, 0.1), (11, True, 0.1)],
)
def test_rendered_dots_sit_at_their_ground_truth_positions(
    seed: int, warp: bool, bound: float
) -> None:
    # Camera with perspective, a non-rigid affine and optionally a smooth warp: the intensity
    # centroid of each rendered dot must match the dot's ground-truth track to a small fraction
    # of a pixel (a half-pixel convention slip would put it 0.5 px off).
    video, dots = _dot_video(seed, warp)
    sprite = video.layers[1]
    truth = sprite.to_image(
        np.broadcast_to(dots[:, None], (len(dots), video.n_frames, 2)),
        np.broadcast_to(np.arange(video.n_frames), (len(dots), video.n_frames)),
    )
    errors = []
    r = 5
    for t in range(video.n_frames):
        frame = video.frame(t)[..., 0].astype(np.float64)
        for x, y in truth[:, t]:
            col, row = int(x), int(y)
            if not (r <= col < video.width - r and r <= row < video.height - r):
                continue
            window = frame[row - r : row + r + 1, col - r : col + r + 1]
            rows, cols = np.mgrid[row - r : row + r + 1, col - r : col + r + 1] + 0.5
            centroid = np.array([(window * cols).sum(), (window * rows).sum()]) / window.sum()
            errors.append(np.hypot(*(centroid - (x, y))))
    errors = np.array(errors)
    assert len(errors) > 60
    assert errors.max() < bound
    assert errors.mean() < 0.03


def test_integer_translation_renders_exactly_shifted_pixels() -> None:
    video = make_translation_video(0, n_frames=4, height=64, width=80, velocity=(3.0, -2.0))
    a, b = video.frame(1).astype(int), video.frame(2).astype(int)
    # b[y - 2, x + 3] == a[y, x] wherever both are inside the frame.
    assert np.array_equal(b[:-2, 3:], a[2:, :-3])
    flow, occluded = video.true_flow(1, 2)
    assert np.allclose(flow, (3.0, -2.0), atol=1e-9)
    assert occluded[:2].all() and occluded[:, -3:].all() and not occluded[2:, :-3].any()


def test_tracks_start_at_the_query_and_invert_exactly(video: SyntheticVideo) -> None:
    sample = video.sample_tracks(200, np.random.default_rng(0))
    t = sample.queries[:, 0].astype(int)
    n = np.arange(len(t))
    assert np.allclose(sample.points[n, t], sample.queries[:, 1:], atol=1e-9)
    assert not sample.occluded[n, t].any()
    # Re-querying a visible point in another frame gives back the same track.
    other = (t + 13) % video.n_frames
    visible = ~sample.occluded[n, other]
    assert visible.sum() > 50
    again = np.column_stack([other, sample.points[n, other]])[visible]
    points, occluded = video.tracks(again)
    assert np.allclose(points, sample.points[visible], atol=1e-6)
    assert np.array_equal(occluded, sample.occluded[visible])


def test_samples_cover_background_and_objects(video: SyntheticVideo) -> None:
    sample = video.sample_tracks(300, np.random.default_rng(1), object_fraction=0.5)
    on_objects = (sample.layers > 0).mean()
    assert 0.35 < on_objects < 0.65
    assert len(np.unique(sample.layers)) >= 3
    fixed = video.sample_tracks(20, np.random.default_rng(2), query_frame=5)
    assert (fixed.queries[:, 0] == 5).all()


def test_occlusion_agrees_with_the_rendered_layers(video: SyntheticVideo) -> None:
    sample = video.sample_tracks(300, np.random.default_rng(3))
    x, y = sample.points[..., 0], sample.points[..., 1]
    inside = (x >= 0) & (x < video.width) & (y >= 0) & (y < video.height)
    agree = []
    for t in range(video.n_frames):
        labels = video.label_map(t)
        on = inside[:, t]
        seen = labels[y[on, t].astype(int), x[on, t].astype(int)] == sample.layers[on]
        agree.append(seen == ~sample.occluded[on, t])
    agree = np.concatenate(agree)
    # Disagreement only where a point is within a pixel of an occluding edge.
    assert agree.mean() > 0.98
    assert sample.occluded[~inside].all()
    # Points do get hidden behind nearer layers, not only by leaving the frame.
    assert (sample.occluded & inside).any()


def test_true_flow_is_the_tracks_of_pixel_centres(video: SyntheticVideo) -> None:
    flow, occluded = video.true_flow(20, 21)
    backward, _ = video.true_flow(21, 20)
    assert flow.shape == (video.height, video.width, 2) and flow.dtype == np.float32
    rows, cols = np.mgrid[0 : video.height : 9, 0 : video.width : 7]
    queries = np.column_stack([np.full(rows.size, 20), cols.ravel() + 0.5, rows.ravel() + 0.5])
    points, occ = video.tracks(queries)
    assert np.allclose(flow[rows, cols].reshape(-1, 2), points[:, 21] - points[:, 20], atol=1e-4)
    assert np.array_equal(occluded[rows, cols].ravel(), occ[:, 21])
    assert np.abs(flow).max() > 0.5  # the scene moves
    assert not np.allclose(flow, -backward, atol=1e-3)  # backward flow is its own field


def test_an_exiting_object_leaves_the_frame() -> None:
    video = make_video(5, n_frames=50, height=96, width=96, n_objects=1, exiting_objects=1)
    sample = video.sample_tracks(50, np.random.default_rng(0), object_fraction=1.0, query_frame=0)
    on_object = sample.layers == 1  # a few sub-pixel samples fall just off its edge
    assert on_object.sum() > 40
    x, y = sample.points[on_object, -1, 0], sample.points[on_object, -1, 1]
    outside = (x < 0) | (x >= 96) | (y < 0) | (y >= 96)
    assert outside.all() and sample.occluded[on_object, -1].all()
    assert video.label_map(49).max() == 0


def test_warp_inverts_to_its_rest_points() -> None:
    rng = np.random.default_rng(0)
    warp = Warp(
        amplitudes=np.full((2, 2), 2.0),
        directions=np.array([[1.0, 0.0], [0.6, 0.8]]),
        frequencies=np.array([[0.01, 0.02], [-0.015, 0.0]]),
        phases=np.array([0.3, 1.0]),
    )
    v = rng.uniform(0, 100, (500, 2))
    assert np.abs(warp.apply(v, 1) - v).max() > 1.0
    assert np.allclose(warp.invert(warp.apply(v, 1), 1), v, atol=1e-8)
    with pytest.raises(ValueError, match="Lipschitz"):
        Warp(np.full((1, 1), 10.0), np.array([[1.0, 0.0]]), np.array([[0.05, 0.0]]), np.zeros(1))


def test_same_seed_same_video_other_seed_other_video() -> None:
    a = make_video(1, n_frames=6, height=48, width=64)
    b = make_video(1, n_frames=6, height=48, width=64)
    c = make_video(2, n_frames=6, height=48, width=64)
    assert a.frames.shape == (6, 48, 64, 3) and a.frames.dtype == np.uint8
    assert np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.frame(3), a.frames[3])  # frames are independent of render order
    assert not np.array_equal(a.frames, c.frames)
    q = np.array([[2, 10.3, 20.7]])
    assert np.array_equal(a.tracks(q)[0], b.tracks(q)[0])


def test_appearance_options_change_pixels_not_geometry() -> None:
    clean = make_video(4, n_frames=3, height=64, width=64, noise_sigma=0.0, lighting=0.0)
    noisy = make_video(4, n_frames=3, height=64, width=64, noise_sigma=5.0, lighting=0.0)
    jpeg = make_video(
        4, n_frames=3, height=64, width=64, noise_sigma=0.0, lighting=0.0, jpeg_quality=40
    )
    lit = make_video(4, n_frames=3, height=64, width=64, noise_sigma=0.0, lighting=3.0)
    diff = noisy.frames.astype(float) - clean.frames
    assert 4.0 < diff.std() < 5.5 and abs(diff.mean()) < 0.5
    jpeg_error = np.abs(jpeg.frames.astype(float) - clean.frames).mean()
    assert 0.5 < jpeg_error < 10
    assert np.abs(lit.frames.astype(float) - clean.frames).mean() > 2
    q = np.array([[1, 30.0, 30.0]])
    assert np.array_equal(clean.tracks(q)[0], lit.tracks(q)[0])


def test_bad_arguments_are_rejected(video: SyntheticVideo) -> None:
    with pytest.raises(TypeError):
        make_video(0, n_frames=2, colour="red")
    with pytest.raises(ValueError, match="inside the frame"):
        video.tracks(np.array([[0, -1.0, 5.0]]))
    with pytest.raises(ValueError, match="integers"):
        video.tracks(np.array([[0.5, 1.0, 5.0]]))
    with pytest.raises(ValueError, match="integers"):
        video.tracks(np.array([[video.n_frames, 1.0, 5.0]]))
    with pytest.raises(IndexError):
        video.frame(video.n_frames)


def test_write_video_encodes_h264_that_decodes_to_the_frames(tmp_path) -> None:
    video = make_video(9, n_frames=12, height=64, width=96)
    path = tmp_path / "clip.mp4"
    write_video(video, path, fps=25)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert stream.average_rate == 25
        decoded = np.stack([f.to_ndarray(format="rgb24") for f in container.decode(stream)])
    assert decoded.shape == video.frames.shape
    mse = np.mean((decoded.astype(float) - video.frames) ** 2)
    assert 10 * np.log10(255**2 / mse) > 30
    with pytest.raises(ValueError, match="even"):
        write_video(video.frames[:, :63], tmp_path / "odd.mp4")
