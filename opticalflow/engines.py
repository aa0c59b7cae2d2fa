"""Dense optical flow engines behind one small interface, and flow for a whole video.

The track assist follows precomputed flow (DESIGN.md, "Track assist"), so every engine
produces the same thing: ``flow[row, col] = (dx, dy)`` float32 ``[H, W, 2]``, where the centre
of pixel ``(col, row)`` of frame a moves to in frame b. Engines:

- ``dis`` (the default), ``dis-medium``, ``dis-fast``, ``dis-ultrafast``: OpenCV's Dense
  Inverse Search. Of its presets MEDIUM is clearly the most accurate (mean end-point error on
  synthetic ground truth of 0.24 / 0.20 / 0.16 px at 256x256 / 480p / 1080p, against 0.32 /
  0.33 / 0.28 for FAST and 0.44 / 0.42 / 0.40 for ULTRAFAST) but about five times slower
  than FAST: both directions of a 250-frame 1080p video, stored, project to 135-153 s with
  MEDIUM on this shared two-core machine, over the two-minute target, and to 38-51 s with
  FAST. So ``dis``
  runs MEDIUM on frames up to 720p and FAST above (:func:`auto_dis_preset`); the explicit
  presets stay available. ``benchmarks/flow_speed.py`` prints these measurements.
- ``farneback``: OpenCV's polynomial-expansion flow, with parameters tuned on the same data.
  It is less accurate than every DIS preset (0.58 / 0.61 / 1.19 px) and slower than MEDIUM.
- ``deepflow``: OpenCV's DeepFlow (:class:`DeepFlow`), fewer large errors than DIS near
  occlusion boundaries for about 25x its time: an opt-in for short clips.

:func:`compute_video_flow` streams a video's frames through an engine and writes forward
(``i -> i + k``) and backward (``i + k -> i``) flow for every pair ``k`` apart, for each
interval ``k`` the :class:`FlowSink` asks for (1, and the skips), into it
(``opticalflow.store.FlowStore`` is one), holding only the last ``k + 1`` frames and one
field of flow at a time, so memory stays bounded for long 1080p videos;
:func:`flows_in_memory` runs it into memory, for clips.
"""

from __future__ import annotations

import functools
import os
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Literal, Protocol

import cv2
import numpy as np

Direction = Literal["forward", "backward"]


class FlowEngineUnavailable(RuntimeError):
    """The requested engine cannot be built here (unknown, or missing what it needs)."""


class FlowEngine(ABC):
    """Base of the engines: ``compute(frame_a, frame_b) -> [H, W, 2]`` float32.

    Frames are uint8 RGB ``[H, W, 3]`` or grey ``[H, W]``. :meth:`prepare` turns a frame into
    the engine's input once, so a video pipeline converts each frame only once and calls
    :meth:`compute_prepared`. The result depends on the two frames only.

    ``one_core``: the engine runs on one core, so :func:`compute_video_flow` computes a
    frame's fields side by side (OpenCV's DIS and Farneback spread over the cores themselves).
    """

    name: str
    one_core: bool = False

    def resolved(self, height: int, width: int) -> str:
        """The name of what runs on frames of this size (an automatic preset resolved), to
        record with the flow it computes."""
        return self.name

    def prepare(self, frame: np.ndarray) -> Any:
        """The engine's input for one frame (default: contiguous 8-bit grey)."""
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3):
            raise ValueError(
                f"frames must be uint8 [H, W] or [H, W, 3], got {frame.dtype} {frame.shape}"
            )
        if frame.ndim == 3:
            return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
        return np.ascontiguousarray(frame)

    @abstractmethod
    def compute_prepared(self, a: Any, b: Any) -> np.ndarray:
        """Flow between two :meth:`prepare` results."""

    def compute(self, frame_a: np.ndarray, frame_b: np.ndarray) -> np.ndarray:
        """Flow from ``frame_a`` to ``frame_b``, float32 ``[H, W, 2]`` as ``(dx, dy)``."""
        if frame_a.shape != frame_b.shape:
            raise ValueError(f"frames differ in shape: {frame_a.shape} vs {frame_b.shape}")
        return self.compute_prepared(self.prepare(frame_a), self.prepare(frame_b))


DIS_PRESETS: dict[str, int] = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}
MEDIUM_MAX_PIXELS = 1280 * 720  # largest frame on which the default engine runs MEDIUM


def auto_dis_preset(height: int, width: int) -> str:
    """The preset of the default engine for frames of this size: MEDIUM, the most accurate,
    up to 720p; FAST above, where MEDIUM would take more than two minutes for a 250-frame
    1080p video on two cores (FAST: well under one)."""
    return "medium" if height * width <= MEDIUM_MAX_PIXELS else "fast"


class DISFlow(FlowEngine):
    """OpenCV Dense Inverse Search at one of :data:`DIS_PRESETS`, or, without a preset, at
    :func:`auto_dis_preset` of the frame size (the default engine, ``dis``).

    A fresh OpenCV object per pair: a reused one can return different flow for the same
    frames depending on earlier calls (up to 0.15 px at 64x80, 3 px after a call at another
    size), while a fresh one costs only its buffer allocation.
    """

    def __init__(self, preset: str | None = None) -> None:
        if preset is not None and preset not in DIS_PRESETS:
            raise ValueError(f"DIS preset must be one of {sorted(DIS_PRESETS)}, not {preset!r}")
        self.name = "dis" if preset is None else f"dis-{preset}"
        self._preset = preset

    def resolved(self, height: int, width: int) -> str:
        return f"dis-{self._preset or auto_dis_preset(height, width)}"

    def compute_prepared(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        preset = self._preset or auto_dis_preset(*a.shape[:2])
        return cv2.DISOpticalFlow_create(DIS_PRESETS[preset]).calc(a, b, None)


class FarnebackFlow(FlowEngine):
    """OpenCV Farneback flow. Defaults were the best of a small grid on synthetic ground
    truth (six pyramid levels and a 25-pixel window beat OpenCV's usual 5 and 15)."""

    name = "farneback"

    def __init__(
        self,
        pyr_scale: float = 0.5,
        levels: int = 6,
        winsize: int = 25,
        iterations: int = 3,
        poly_n: int = 5,
        poly_sigma: float = 1.1,
    ) -> None:
        self._params = (pyr_scale, levels, winsize, iterations, poly_n, poly_sigma, 0)

    def compute_prepared(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return cv2.calcOpticalFlowFarneback(a, b, None, *self._params)


class DeepFlow(FlowEngine):
    """OpenCV's DeepFlow (``cv2.optflow``, from the contrib modules), with its defaults: a
    variational flow that matches patches at several scales (Weinzaepfel et al., ICCV 2013).
    Its point error on the hard scenes is about DIS MEDIUM's at the median but it has fewer
    large errors, most of all near occlusion boundaries, for about 25x the time
    (``benchmarks/flow_engines.py``): for short clips where ingest time matters less than
    clicks. A fresh object per pair, as for DIS."""

    name = "deepflow"
    one_core = True

    def __init__(self) -> None:
        if not hasattr(cv2, "optflow"):
            raise FlowEngineUnavailable(
                "deepflow needs OpenCV's contrib modules (opencv-contrib-python-headless)"
            )

    def compute_prepared(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return cv2.optflow.createOptFlow_DeepFlow().calc(a, b, None)


ENGINES: dict[str, Callable[..., FlowEngine]] = {
    "dis": DISFlow,
    **{f"dis-{p}": functools.partial(DISFlow, p) for p in DIS_PRESETS},
    "farneback": FarnebackFlow,
    "deepflow": DeepFlow,
}
DEFAULT_ENGINE = "dis"


def get_engine(name: str = DEFAULT_ENGINE, **options: Any) -> FlowEngine:
    """A new engine by registry name (see :data:`ENGINES`); ``options`` go to its factory."""
    try:
        factory = ENGINES[name]
    except KeyError:
        raise FlowEngineUnavailable(
            f"unknown flow engine {name!r}; known: {', '.join(sorted(ENGINES))}"
        ) from None
    return factory(**options)


class FlowSink(Protocol):
    """Where :func:`compute_video_flow` puts its output (``FlowStore`` implements it):
    ``intervals`` are the frame intervals it takes, 1 (consecutive frames) and any skips."""

    n_pairs: int
    intervals: tuple[int, ...]

    def write(self, direction: Direction, i: int, flow: np.ndarray, interval: int = 1) -> int: ...

    def mark_complete(self) -> None: ...


def compute_video_flow(
    frames: Iterable[np.ndarray],
    engine: FlowEngine,
    sink: FlowSink,
    on_progress: Callable[[float], None] | None = None,
) -> None:
    """Forward and backward flow of every pair of ``frames`` ``k`` apart, for each interval
    ``k`` of ``sink.intervals``, into ``sink``.

    ``frames`` may be any iterable (a decoder's generator is fine) and must yield exactly
    ``sink.n_pairs + 1`` frames; only the last ``max(intervals) + 1`` prepared frames and one
    field of flow are held at a time. Fields are computed and written in turn: a writer
    thread beside OpenCV's own threads made the whole slower on two cores
    (``benchmarks/flow_speed.py``). An engine that runs on one core (``one_core``) computes
    a frame's fields side by side instead, one per core, up to two per interval, and holds
    them until they are written in turn. ``on_progress`` gets the fraction of fields written
    after each frame, 1.0 only after ``sink.mark_complete()``. If anything fails the sink is
    left incomplete and the error propagates.
    """
    n_pairs, intervals = sink.n_pairs, sink.intervals
    total = sum(n_pairs + 1 - k for k in intervals)
    recent: deque[Any] = deque(maxlen=max(intervals) + 1)  # recent[-1 - k]: k frames back
    n_frames = done = 0
    side_by_side = min(2 * len(intervals), os.cpu_count() or 1) if engine.one_core else 1

    def compute(field: tuple[Direction, int, int, tuple[Any, Any]]) -> np.ndarray:
        return engine.compute_prepared(*field[3])

    with ThreadPoolExecutor(side_by_side) as pool:
        for frame in frames:
            n_frames += 1
            if n_frames > n_pairs + 1:
                break
            recent.append(engine.prepare(frame))
            current = recent[-1]
            fields = []  # (direction, first frame, interval, the two frames)
            for k in intervals:
                if k < len(recent):
                    before, i = recent[-1 - k], n_frames - 1 - k
                    fields.append(("forward", i, k, (before, current)))
                    fields.append(("backward", i, k, (current, before)))
            flows = pool.map(compute, fields) if side_by_side > 1 else map(compute, fields)
            for (direction, i, k, _), flow in zip(fields, flows, strict=True):
                sink.write(direction, i, flow, k)
            done += len(fields) // 2
            if on_progress is not None and 0 < done < total:
                on_progress(done / total)
    if n_frames != n_pairs + 1:
        more = "more than" if n_frames > n_pairs + 1 else f"only {n_frames}, not"
        raise ValueError(f"the video has {more} the {n_pairs + 1} frames the flow sink expects")
    sink.mark_complete()
    if on_progress is not None:
        on_progress(1.0)


SKIP_INTERVALS = (2, 4, 8, 16, 32)
"""Frame intervals of the skips that the model's evaluation chains with by default
(``benchmarks/tapnet_eval.py``; ``opticalflow.chains`` chooses among them)."""


def flows_in_memory(
    frames: Any, engine: FlowEngine, intervals: Iterable[int]
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Flow between frames ``k`` apart for each interval ``k`` shorter than the video (1 for
    consecutive frames, more for skips): ``k -> (forward_k, backward_k)``, both ``[T-k, H,
    W, 2]``, ``forward_k[i]`` from frame ``i`` to ``i + k`` and ``backward_k[i]`` back
    (``opticalflow.fields.Skips``), computed by :func:`compute_video_flow` into memory: for
    clips, not whole long videos. ``frames`` is ``[T, H, W, 3]`` or any object with a length
    whose items are frames."""
    n_frames = len(frames)
    sink = _ArraySink(n_frames, [k for k in intervals if k < n_frames])
    if not sink.intervals:
        return {}
    compute_video_flow((frames[t] for t in range(n_frames)), engine, sink)
    return {k: (np.stack(sink.fields["forward", k]), np.stack(sink.fields["backward", k]))
            for k in sink.intervals}  # fmt: skip


class _ArraySink:
    """A :class:`FlowSink` that keeps every field in memory, for :func:`flows_in_memory`."""

    def __init__(self, n_frames: int, intervals: Iterable[int]) -> None:
        self.n_pairs = n_frames - 1
        self.intervals = tuple(sorted(set(intervals)))
        self.fields: dict[tuple[Direction, int], list[Any]] = {
            (d, k): [None] * (n_frames - k) for k in self.intervals for d in ("forward", "backward")
        }

    def write(self, direction: Direction, i: int, flow: np.ndarray, interval: int = 1) -> int:
        self.fields[direction, interval][i] = flow
        return 0

    def mark_complete(self) -> None:
        pass
