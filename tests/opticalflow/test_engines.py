"""Flow engines against exact synthetic ground truth, the registry, and the video pipeline."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from opticalflow.engines import (
    DEFAULT_ENGINE,
    ENGINES,
    DISFlow,
    FlowEngineUnavailable,
    auto_dis_preset,
    compute_video_flow,
    flows_in_memory,
    get_engine,
)
from scenes.gentle import make_translation_video, make_video

VELOCITY = (2.3, -1.6)  # px per frame, deliberately sub-pixel


@pytest.fixture(scope="module")
def translation() -> tuple[np.ndarray, np.ndarray]:
    video = make_translation_video(
        0, n_frames=4, height=128, width=160, velocity=VELOCITY, noise_sigma=1.0
    )
    return video.frame(1), video.frame(2)


@pytest.mark.parametrize(
    ("name", "bound"),
    # Mean end-point error away from the border (where content enters): measured 0.47, 0.30,
    # 0.11, 0.26 and 0.02 px.
    [
        ("dis-ultrafast", 0.7),
        ("dis-fast", 0.45),
        ("dis-medium", 0.2),
        ("farneback", 0.4),
        ("deepflow", 0.1),
    ],
)
def test_engines_recover_a_known_translation(
    translation: tuple[np.ndarray, np.ndarray], name: str, bound: float
) -> None:
    a, b = translation
    engine = get_engine(name)
    forward = engine.compute(a, b)
    backward = engine.compute(b, a)
    assert forward.shape == (128, 160, 2) and forward.dtype == np.float32
    inner = (slice(8, -8), slice(8, -8))
    assert np.linalg.norm(forward - VELOCITY, axis=-1)[inner].mean() < bound
    assert np.linalg.norm(backward + VELOCITY, axis=-1)[inner].mean() < bound


def test_default_engine_follows_a_scene_with_objects_and_camera_shake() -> None:
    engine = get_engine()
    errors, motion = [], []
    for seed in (2, 4):
        video = make_video(seed, n_frames=40, height=256, width=256)
        for t in (5, 20, 35):
            truth, occluded = video.true_flow(t, t + 1)
            flow = engine.compute(video.frame(t), video.frame(t + 1))
            errors.append(np.linalg.norm(flow - truth, axis=-1)[~occluded].mean())
            motion.append(np.linalg.norm(truth, axis=-1)[~occluded].mean())
    # Measured: 0.17 px mean error for 1.8 px mean motion (zero flow would score 1.8).
    assert np.mean(errors) < 0.3
    assert max(e / m for e, m in zip(errors, motion, strict=True)) < 0.5


def test_flow_depends_on_the_frames_only_and_grey_equals_rgb(translation) -> None:
    a, b = translation
    engine = DISFlow("fast")
    first = engine.compute(a, b)
    engine.compute(a[:64, :64], b[:64, :64])  # an OpenCV DIS object reused would now drift
    assert np.array_equal(engine.compute(a, b), first)
    grey = [engine.prepare(f) for f in (a, b)]
    assert np.array_equal(engine.compute(*grey), first)
    with pytest.raises(ValueError, match="uint8"):
        engine.compute(a.astype(np.float32), b.astype(np.float32))
    with pytest.raises(ValueError, match="shape"):
        engine.compute(a, b[:-1])


def test_registry_names_engines_and_refuses_what_it_cannot_build() -> None:
    assert DEFAULT_ENGINE == "dis" and get_engine().name == "dis"
    assert get_engine("dis", preset="ultrafast").name == "dis-ultrafast"
    for name in ENGINES:
        assert get_engine(name).name == name  # a recorded engine name builds the same engine
    assert get_engine("farneback").name == "farneback"
    assert {"dis-ultrafast", "dis-fast", "dis-medium", "farneback", "deepflow"} <= set(ENGINES)
    with pytest.raises(FlowEngineUnavailable, match="unknown flow engine 'pwc'"):
        get_engine("pwc")
    with pytest.raises(ValueError, match="preset"):
        DISFlow("slow")


def test_default_engine_runs_medium_up_to_720p_and_fast_above() -> None:
    assert auto_dis_preset(720, 1280) == auto_dis_preset(480, 854) == "medium"
    assert auto_dis_preset(1080, 1920) == auto_dis_preset(721, 1280) == "fast"
    assert get_engine().resolved(720, 1280) == "dis-medium"  # recorded with the flow
    assert get_engine().resolved(1080, 1920) == "dis-fast"
    assert get_engine("dis-ultrafast").resolved(256, 256) == "dis-ultrafast"
    assert get_engine("deepflow").resolved(1080, 1920) == "deepflow"
    rng = np.random.default_rng(0)
    for (height, width), preset in (((96, 128), "medium"), ((1080, 1920), "fast")):
        small = cv2.GaussianBlur(rng.uniform(0, 255, (height // 4, width // 4)), (0, 0), 1.5)
        a = cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC).astype(np.uint8)
        b = np.roll(a, (1, 2), axis=(0, 1))
        flow = get_engine().compute(a, b)
        assert np.array_equal(flow, DISFlow(preset).compute(a, b))
        assert not np.array_equal(flow, DISFlow("ultrafast").compute(a, b))


class MemorySink:
    """Collects what compute_video_flow writes."""

    def __init__(self, n_pairs: int, skips: tuple[int, ...] = ()) -> None:
        self.n_pairs = n_pairs
        self.intervals = (1, *skips)
        self.fields: dict[tuple[str, int] | tuple[str, int, int], np.ndarray] = {}
        self.order: list[tuple[str, int]] = []
        self.completed = False

    def write(self, direction: str, i: int, flow: np.ndarray, interval: int = 1) -> int:
        assert not self.completed
        if interval == 1:
            self.fields[direction, i] = flow
            self.order.append((direction, i))
        else:
            self.fields[direction, i, interval] = flow
        return 0

    def mark_complete(self) -> None:
        self.completed = True


def test_video_flow_writes_every_pair_both_ways_streaming() -> None:
    video = make_video(3, n_frames=9, height=64, width=80)
    engine = get_engine("dis-fast")
    sink = MemorySink(8)
    progress: list[float] = []

    def frames() -> Iterator[np.ndarray]:
        for t in range(video.n_frames):
            # Streaming: frame t is requested only once pairs 0..t-2 are written.
            assert t - len(sink.order) // 2 <= 1
            yield video.frame(t)

    compute_video_flow(frames(), engine, sink, on_progress=progress.append)
    assert sink.completed
    assert sorted(sink.order) == sorted((d, i) for d in ("forward", "backward") for i in range(8))
    for i in (0, 7):
        a, b = video.frame(i), video.frame(i + 1)
        assert np.array_equal(sink.fields["forward", i], engine.compute(a, b))
        assert np.array_equal(sink.fields["backward", i], engine.compute(b, a))
        assert not np.array_equal(sink.fields["forward", i], -sink.fields["backward", i])
    assert progress == sorted(progress) and progress[-1] == 1.0 and len(progress) == 8


def test_video_flow_writes_the_skips_from_the_frames_it_keeps() -> None:
    video = make_video(4, n_frames=9, height=48, width=64)
    engine = get_engine("dis-fast")
    sink = MemorySink(8, skips=(3, 8))
    progress: list[float] = []
    compute_video_flow(video.iter_frames(), engine, sink, on_progress=progress.append)
    assert sink.completed
    skipped = sorted(key[1:] for key in sink.fields if len(key) == 3 and key[0] == "forward")
    assert skipped == sorted((i, k) for k in (3, 8) for i in range(9 - k))
    for i, k in ((0, 3), (5, 3), (0, 8)):
        a, b = video.frame(i), video.frame(i + k)
        assert np.array_equal(sink.fields["forward", i, k], engine.compute(a, b))
        assert np.array_equal(sink.fields["backward", i, k], engine.compute(b, a))
    assert progress == sorted(progress) and progress[-1] == 1.0


@pytest.mark.parametrize("n_frames", [5, 7])
def test_video_flow_rejects_a_frame_count_the_sink_does_not_expect(n_frames: int) -> None:
    frames = make_video(3, n_frames=n_frames, height=32, width=32).frames
    sink = MemorySink(5)
    with pytest.raises(ValueError, match="6 frames"):
        compute_video_flow(frames, get_engine("dis-ultrafast"), sink)
    assert not sink.completed


def test_flows_in_memory_span_k_frames_both_ways_for_intervals_shorter_than_the_video() -> None:
    video = make_translation_video(0, n_frames=6, height=96, width=128, velocity=VELOCITY)
    frames = np.stack([video.frame(t) for t in range(6)])
    skips = flows_in_memory(frames, get_engine("dis-medium"), (2, 4, 6))
    assert sorted(skips) == [2, 4]  # 6 frames have no pair 6 apart
    for k, (forward, backward) in skips.items():
        assert forward.shape == backward.shape == (6 - k, 96, 128, 2)
        inner = (slice(None), slice(24, 72), slice(32, 96))  # away from entering content
        np.testing.assert_allclose(forward[inner].mean(axis=(0, 1, 2)), np.multiply(VELOCITY, k),
                                   atol=0.1 * k)  # fmt: skip
        np.testing.assert_allclose(backward[inner].mean(axis=(0, 1, 2)),
                                   -np.multiply(VELOCITY, k), atol=0.1 * k)  # fmt: skip


def test_a_one_core_engine_computes_a_frames_fields_side_by_side_with_the_same_result() -> None:
    """DeepFlow runs on one core: its fields of a frame are computed in threads, and what is
    written is what computing them one at a time gives, in the same order."""
    video = make_video(5, n_frames=6, height=48, width=64)
    engine = get_engine("deepflow")
    assert engine.one_core and not get_engine("dis").one_core
    sink = MemorySink(5, skips=(2,))
    compute_video_flow(video.iter_frames(), engine, sink)
    assert sink.completed
    assert sink.order == [(d, i) for i in range(5) for d in ("forward", "backward")]
    for i, k in ((0, 1), (4, 1), (0, 2), (3, 2)):
        a, b = video.frame(i), video.frame(i + k)
        forward, backward = (("forward", i), ("backward", i)) if k == 1 else (
            ("forward", i, k), ("backward", i, k))  # fmt: skip
        assert np.array_equal(sink.fields[forward], engine.compute(a, b))
        assert np.array_equal(sink.fields[backward], engine.compute(b, a))
