"""Streaming writers for the three TAP-Vid pickle formats (defined in ``formats``).

``DavisWriter(path)``, ``RgbStackingWriter(path)`` and ``KineticsWriter(folder, n_shards)``
take one video at a time through ``add(name, frames, points_px, occluded, width, height,
resolution)`` and finish with ``close()`` (or use them as context managers: an exception
inside the block discards everything written, as does a failure while writing a video).
Output goes to ``*.partial`` files that are renamed into place on ``close()``, so a failed
export never leaves a truncated dataset.

What ``add`` does to a video:

- points ``[N, T, 2]`` in pixels ``(x, y)`` of the ``width x height`` frames become
  normalised ``(x / W, y / H)`` float32; they are unchanged by resizing, because normalised
  coordinates do not depend on the resolution;
- **fill rule**: points on occluded frames are never NaN. Each occluded frame takes the
  position of the nearest visible frame of its track (in frames; a tie goes to the earlier
  frame), and a track that is never visible is ``(0, 0)`` throughout. Input positions on
  occluded frames are ignored (they may be NaN);
- ``resolution=256`` resizes every frame to 256x256 with ``cv2.INTER_AREA``;
  ``"native"`` keeps the frames as given (frames must be uint8 ``[height, width, 3]``);
- the result is validated with the reader's rules (``formats.check_tracks``) before
  anything is written, so bad input raises ``TapVidFormatError`` and writes nothing.

Memory. Kinetics frames are JPEG-encoded as they arrive, and each video's record is
appended to its shard's pickle at once, so the writer holds one video's JPEG bytes. A
DAVIS dict or an RGB-Stacking list is one pickle, which ``pickle.dump`` would need whole;
instead these writers emit the container's pickle opcodes themselves and pickle each video
on its own as it is added, so they hold one video: its frame array at the output
resolution, two to three times over while it is pickled (the array, pickle's copy of its
bytes, the pickler's buffer; the tests measure about twice). The stream uses protocol 3:
its memo opcodes carry explicit indices, so each entry's independent memo only reuses the
loader's slots and never refers to another entry's objects (protocol 4 numbers memo slots
implicitly, which would break).
Protocol 3 limits one frame array to under 4 GiB (e.g. 690 frames of 1080p).
"""

from __future__ import annotations

import os
import pickle
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self

import cv2
import numpy as np

from model.tapvid.errors import TapVidFormatError
from model.tapvid.formats import SHARD_PATTERN, Format, check_tracks, shard_name
from model.tapvid.metrics import EVAL_SIZE

Resolution = Literal[256, "native"]
PICKLE_PROTOCOL = 3  # see the module docstring: explicit memo indices
MAX_ARRAY_BYTES = 2**32 - 1  # protocol 3's limit for one bytes object


def fill_occluded(points: np.ndarray, occluded: np.ndarray) -> np.ndarray:
    """A copy of ``points`` ``[N, T, 2]`` with occluded frames filled by the fill rule.

    Each occluded frame ``t`` takes the position of the visible frame nearest to ``t`` (the
    earlier one on a tie); a never-visible track becomes ``(0, 0)`` on every frame.
    """
    filled = np.zeros_like(points)
    frames = np.arange(points.shape[1])
    for n in range(points.shape[0]):
        visible = np.flatnonzero(~occluded[n])
        if visible.size == 0:
            continue
        index = np.searchsorted(visible, frames)  # per frame: first visible frame >= t
        after = visible[np.minimum(index, visible.size - 1)]
        before = visible[np.maximum(index - 1, 0)]
        nearest = np.where(frames - before <= after - frames, before, after)
        filled[n] = points[n, nearest]
    return filled


def _prepare_tracks(points_px: Any, occluded: Any, width: int, height: int, where: str):
    """Pixels -> normalised float32 points, filled and validated; ``(points, occluded)``."""
    points = np.asarray(points_px, dtype=np.float64)
    occluded = np.asarray(occluded)
    if points.ndim != 3 or points.shape[-1] != 2:
        raise TapVidFormatError(f"{where}: points_px has shape {points.shape}, expected [N, T, 2]")
    if occluded.dtype != np.bool_ or occluded.shape != points.shape[:2]:
        raise TapVidFormatError(
            f"{where}: occluded must be bool {points.shape[:2]}, got {occluded.dtype} "
            f"{occluded.shape}"
        )
    normalised = fill_occluded(points / np.array([width, height]), occluded).astype(np.float32)
    check_tracks(normalised, occluded, points.shape[1], where)
    return normalised, occluded


def _frames(
    frames: np.ndarray | Iterable[np.ndarray],
    width: int,
    height: int,
    resolution: Resolution,
    where: str,
) -> Iterator[np.ndarray]:
    """Validate each ``[height, width, 3]`` uint8 frame and resize it for ``resolution``."""
    for t, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.shape != (height, width, 3):
            raise TapVidFormatError(
                f"{where}: frame {t} is {frame.dtype} {frame.shape}, expected uint8 "
                f"{(height, width, 3)}"
            )
        if resolution == EVAL_SIZE:
            frame = cv2.resize(frame, (EVAL_SIZE, EVAL_SIZE), interpolation=cv2.INTER_AREA)
        yield frame


class _PickleStream:
    """One pickle of a dict or a list, written an entry at a time (module docstring)."""

    def __init__(self, path: Path, container: Literal["dict", "list"]) -> None:
        self.path = path
        self._partial = path.with_name(path.name + ".partial")
        self._file = open(self._partial, "wb")
        self._file.write(pickle.PROTO + bytes([PICKLE_PROTOCOL]))
        self._file.write(pickle.EMPTY_DICT if container == "dict" else pickle.EMPTY_LIST)

    def _dump(self, obj: Any) -> None:
        """Pickle ``obj`` with a fresh memo, leaving its value on the loader's stack."""
        pickle.Pickler(self._file, protocol=PICKLE_PROTOCOL).dump(obj)
        self._file.seek(-1, os.SEEK_CUR)  # the next write overwrites this pickle's STOP

    def set_item(self, key: str, value: Any) -> None:
        self._dump(key)
        self._dump(value)
        self._file.write(pickle.SETITEM)

    def append(self, value: Any) -> None:
        self._dump(value)
        self._file.write(pickle.APPEND)

    def close(self) -> None:
        self._file.write(pickle.STOP)
        self._file.close()
        os.replace(self._partial, self.path)

    def abort(self) -> None:
        self._file.close()
        self._partial.unlink(missing_ok=True)


class _Writer(ABC):
    """What the three writers share: input checks, the video pipeline, open/close state."""

    fmt: Format

    def __init__(self) -> None:
        self._names: set[str] = set()
        self._open = True

    def add(
        self,
        name: str,
        frames: np.ndarray | Iterable[np.ndarray],
        points_px: np.ndarray,
        occluded: np.ndarray,
        width: int,
        height: int,
        resolution: Resolution = EVAL_SIZE,
    ) -> None:
        """Add one video (rules: module docstring).

        Args:
            name: unique, non-empty video name (DAVIS key, ``video_id`` otherwise).
            frames: uint8 ``[T, H, W, 3]`` RGB, or an iterable of ``[H, W, 3]`` frames.
            points_px: ``[N, T, 2]`` as ``(x, y)`` in pixels of the ``width x height``
                frames (DESIGN.md image coordinates); NaN allowed on occluded frames.
            occluded: bool ``[N, T]``.
            width, height: the frames' size in pixels.
            resolution: ``256`` (frames resized to 256x256) or ``"native"``.
        """
        if not self._open:
            raise RuntimeError(f"{self.fmt} writer is closed")
        where = f"video {name!r}"
        if not isinstance(name, str) or not name:
            raise TapVidFormatError(f"{where}: a video name must be a non-empty str")
        if name in self._names:
            raise TapVidFormatError(f"{where}: this name was already added")
        if resolution not in (EVAL_SIZE, "native"):
            raise ValueError(f"resolution must be 256 or 'native', got {resolution!r}")
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise TapVidFormatError(f"{where}: bad frame size {width}x{height}")
        points, occluded = _prepare_tracks(points_px, occluded, width, height, where)
        video = self._video(_frames(frames, width, height, resolution, where), where)
        if len(video) != points.shape[1]:
            raise TapVidFormatError(
                f"{where}: {len(video)} frames but the tracks have {points.shape[1]}"
            )
        try:
            self._write(name, video, points, occluded)
        except BaseException:  # a half-written entry would corrupt the whole pickle
            self.abort()
            raise
        self._names.add(name)

    def _video(self, frames: Iterator[np.ndarray], where: str) -> Any:
        """The ``"video"`` value: here a uint8 ``[T, h, w, 3]`` array."""
        video = list(frames)
        if not video:
            raise TapVidFormatError(f"{where}: no frames")
        video = np.stack(video)
        if video.nbytes > MAX_ARRAY_BYTES:
            raise TapVidFormatError(
                f"{where}: {video.nbytes} bytes of frames; one video must stay under 4 GiB"
            )
        return video

    @abstractmethod
    def _write(self, name: str, video: Any, points: np.ndarray, occluded: np.ndarray) -> None:
        """Append one validated video to the output."""

    @abstractmethod
    def _streams(self) -> list[_PickleStream]:
        """The pickle streams to finish or discard."""

    def close(self) -> None:
        """Finish the dataset and move it into place."""
        if self._open:
            self._open = False
            for stream in self._streams():
                stream.close()

    def abort(self) -> None:
        """Discard everything written so far."""
        if self._open:
            self._open = False
            for stream in self._streams():
                stream.abort()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class DavisWriter(_Writer):
    """``tapvid-davis``: one pickle at ``path``, a dict ``name -> {video, points, occluded}``."""

    fmt: Format = "tapvid-davis"

    def __init__(self, path: str | Path) -> None:
        super().__init__()
        self._stream = _PickleStream(Path(path), "dict")

    def _write(self, name: str, video: Any, points: np.ndarray, occluded: np.ndarray) -> None:
        self._stream.set_item(name, {"video": video, "points": points, "occluded": occluded})

    def _streams(self) -> list[_PickleStream]:
        return [self._stream]


class RgbStackingWriter(_Writer):
    """``tapvid-rgb-stacking``: one pickle at ``path``, a list of
    ``{video, points, occluded, video_id}`` in the order added."""

    fmt: Format = "tapvid-rgb-stacking"

    def __init__(self, path: str | Path) -> None:
        super().__init__()
        self._stream = _PickleStream(Path(path), "list")

    def _write(self, name: str, video: Any, points: np.ndarray, occluded: np.ndarray) -> None:
        record = {"video": video, "points": points, "occluded": occluded, "video_id": name}
        self._stream.append(record)

    def _streams(self) -> list[_PickleStream]:
        return [self._stream]


class KineticsWriter(_Writer):
    """``tapvid-kinetics``: ``n_shards`` pickles ``0000_of_NNNN.pkl`` ... in ``folder``.

    The ``i``-th video added goes to shard ``i % n_shards``; shards that get no video are
    empty lists. Frames are stored as JPEG (``jpeg_quality``, OpenCV's 0-100 scale). The
    folder is created if needed; shards of a different count already in it are refused,
    since a reader could not tell the two datasets apart.
    """

    fmt: Format = "tapvid-kinetics"

    def __init__(self, folder: str | Path, n_shards: int = 10, jpeg_quality: int = 95) -> None:
        super().__init__()
        if int(n_shards) != n_shards or not 1 <= n_shards <= 9999:
            raise ValueError(f"n_shards must be an integer in 1..9999, got {n_shards!r}")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        stale = [
            p.name
            for p in folder.iterdir()
            if (m := SHARD_PATTERN.match(p.name)) and int(m.group(2)) != n_shards
        ]
        if stale:
            raise FileExistsError(f"{folder} already holds shards of another dataset: {stale}")
        self._jpeg_quality = int(jpeg_quality)
        self._shards = [
            _PickleStream(folder / shard_name(i, n_shards), "list") for i in range(n_shards)
        ]
        self._count = 0

    def _video(self, frames: Iterator[np.ndarray], where: str) -> np.ndarray:
        """The ``"video"`` value: an object array ``[T]`` of JPEG bytes."""
        params = [cv2.IMWRITE_JPEG_QUALITY, self._jpeg_quality]
        encoded = [
            cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), params)[1].tobytes()
            for frame in frames
        ]
        if not encoded:
            raise TapVidFormatError(f"{where}: no frames")
        video = np.empty(len(encoded), dtype=object)
        video[:] = encoded
        return video

    def _write(self, name: str, video: Any, points: np.ndarray, occluded: np.ndarray) -> None:
        record = {"video": video, "points": points, "occluded": occluded, "video_id": name}
        self._shards[self._count % len(self._shards)].append(record)
        self._count += 1

    def _streams(self) -> list[_PickleStream]:
        return self._shards


WRITERS: dict[Format, type[_Writer]] = {
    "tapvid-davis": DavisWriter,
    "tapvid-kinetics": KineticsWriter,
    "tapvid-rgb-stacking": RgbStackingWriter,
}
