"""The three TAP-Vid pickle formats: their definition, validation and reading.

Formats (points are normalised ``(x / W, y / H)``, so ``(0, 0)`` and ``(1, 1)`` are the
outer image corners; ``N`` tracks, ``T`` frames):

- ``tapvid-davis``: one pickle of a dict ``video name -> {"video": uint8 [T, H, W, 3],
  "points": float32 [N, T, 2], "occluded": bool [N, T]}``.
- ``tapvid-rgb-stacking``: one pickle of a list of such dicts. The official file has no
  names; ours may carry an optional ``"video_id"`` str (tapnet's loader ignores it), and
  a video without one is named by its index (``"0"``, ``"1"``, ...).
- ``tapvid-kinetics``: a folder of shards ``0000_of_0010.pkl`` ... ``0009_of_0010.pkl``,
  each a pickle of a list of ``{"video": object array [T] of JPEG bytes, "points",
  "occluded", "video_id": str}``.

Validation rules, shared by the reader and the writers (``model.tapvid.writers``):

- the keys are exactly those above (a missing or an unexpected key is an error);
- ``video`` is uint8 ``[T, H, W, 3]`` with ``T, H, W >= 1`` (kinetics: every element is
  bytes that OpenCV decodes as an image, all frames the same size); ``points`` is float32
  or float64 ``[N, T, 2]`` (``N`` may be 0); ``occluded`` is bool ``[N, T]``;
- every point is finite, occluded frames included (NaN and inf are errors everywhere);
- on *visible* frames a point lies in ``[-COORD_TOLERANCE, 1 + COORD_TOLERANCE]`` on both
  axes; points on occluded frames are meaningless and may be any finite value (our
  writers fill them in range, see ``writers.fill_occluded``).

Pickles are loaded by ``model.tapvid.safe_pickle``, which builds only what the formats hold
(dicts, lists, str, bytes, numbers, numpy arrays) and refuses any other class or function a
file names, so loading a stranger's file runs no code from it. Unpickling errors (a
truncated file, not a pickle at all, a refused class) become ``TapVidFormatError``.

Memory: a DAVIS or RGB-Stacking pickle is one object and is loaded whole; kinetics is
loaded one shard at a time.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from model.tapvid import safe_pickle
from model.tapvid.errors import TapVidFormatError

Format = Literal["tapvid-davis", "tapvid-kinetics", "tapvid-rgb-stacking"]
FORMATS: tuple[Format, ...] = ("tapvid-davis", "tapvid-kinetics", "tapvid-rgb-stacking")
COORD_TOLERANCE = 1e-3  # normalised units: about 1 px at 1000 px, 0.26 px at 256
SHARD_PATTERN = re.compile(r"^(\d{4})_of_(\d{4})\.pkl$")

TRACK_KEYS = frozenset({"video", "points", "occluded"})
KINETICS_KEYS = TRACK_KEYS | {"video_id"}

Video = tuple[str, np.ndarray, np.ndarray, np.ndarray]  # name, frames, points, occluded


def shard_name(index: int, n_shards: int) -> str:
    """``"0003_of_0010.pkl"``: the file name of kinetics shard ``index`` of ``n_shards``."""
    return f"{index:04d}_of_{n_shards:04d}.pkl"


def check_format(fmt: str) -> Format:
    """``fmt`` itself if it names a TAP-Vid format, else ``ValueError``."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown TAP-Vid format {fmt!r}; expected one of {', '.join(FORMATS)}")
    return fmt  # type: ignore[return-value]


def check_tracks(points: Any, occluded: Any, n_frames: int, where: str) -> None:
    """Validate ``points`` (normalised, ``[N, T, 2]``) and ``occluded`` (``[N, T]``).

    Raises ``TapVidFormatError`` prefixed with ``where`` (rules: module docstring).
    """
    if not isinstance(points, np.ndarray) or points.dtype not in (np.float32, np.float64):
        raise TapVidFormatError(
            f"{where}: 'points' must be a float32 (or float64) array, got {_kind(points)}"
        )
    if points.ndim != 3 or points.shape[1:] != (n_frames, 2):
        raise TapVidFormatError(
            f"{where}: 'points' has shape {points.shape}, expected [N, {n_frames}, 2]"
        )
    if not isinstance(occluded, np.ndarray) or occluded.dtype != np.bool_:
        raise TapVidFormatError(f"{where}: 'occluded' must be a bool array, got {_kind(occluded)}")
    if occluded.shape != points.shape[:2]:
        raise TapVidFormatError(
            f"{where}: 'occluded' has shape {occluded.shape}, expected {points.shape[:2]}"
        )
    bad = ~np.isfinite(points).all(axis=-1)
    if bad.any():
        n, t = np.argwhere(bad)[0]
        raise TapVidFormatError(
            f"{where}: 'points' has {int(bad.sum())} non-finite (NaN/inf) entries, "
            f"first at track {n}, frame {t}: {points[n, t].tolist()}"
        )
    out = ~occluded & ((points < -COORD_TOLERANCE) | (points > 1 + COORD_TOLERANCE)).any(-1)
    if out.any():
        n, t = np.argwhere(out)[0]
        raise TapVidFormatError(
            f"{where}: {int(out.sum())} visible points lie outside the image [0, 1] "
            f"(tolerance {COORD_TOLERANCE}), first at track {n}, frame {t}: "
            f"{points[n, t].tolist()}"
        )


def check_frames(frames: Any, where: str) -> None:
    """Validate decoded frames: uint8 ``[T, H, W, 3]`` with ``T, H, W >= 1``."""
    if not isinstance(frames, np.ndarray) or frames.dtype != np.uint8:
        raise TapVidFormatError(f"{where}: 'video' must be a uint8 array, got {_kind(frames)}")
    if frames.ndim != 4 or frames.shape[-1] != 3 or min(frames.shape[:3]) < 1:
        raise TapVidFormatError(
            f"{where}: 'video' has shape {frames.shape}, expected [T, H, W, 3] (non-empty)"
        )


def decode_jpeg_frames(encoded: Any, where: str) -> np.ndarray:
    """Kinetics ``video`` (a sequence of JPEG bytes) -> uint8 ``[T, H, W, 3]`` RGB."""
    if isinstance(encoded, np.ndarray) and encoded.dtype == object and encoded.ndim == 1:
        encoded = list(encoded)
    if not isinstance(encoded, list | tuple) or not encoded:
        raise TapVidFormatError(
            f"{where}: 'video' must be a non-empty 1-D object array of JPEG bytes, "
            f"got {_kind(encoded)}"
        )
    frames = []
    for t, data in enumerate(encoded):
        if not isinstance(data, bytes):
            raise TapVidFormatError(f"{where}: frame {t} is {type(data).__name__}, not bytes")
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
        if bgr is None:
            raise TapVidFormatError(f"{where}: frame {t} is not a decodable JPEG")
        if frames and bgr.shape != frames[0].shape:
            raise TapVidFormatError(
                f"{where}: frame {t} is {bgr.shape[1]}x{bgr.shape[0]}, frame 0 is "
                f"{frames[0].shape[1]}x{frames[0].shape[0]}"
            )
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return np.stack(frames)


def validate_video(
    record: Any, fmt: Format, where: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check one per-video record of ``fmt``; return ``(frames, points float32, occluded)``.

    ``frames`` are uint8 ``[T, H, W, 3]`` (decoded from JPEG for kinetics), ``points``
    float32 ``[N, T, 2]`` normalised ``(x, y)``, ``occluded`` bool ``[N, T]``.
    """
    if not isinstance(record, Mapping):
        raise TapVidFormatError(f"{where}: is a {type(record).__name__}, expected a dict")
    required = KINETICS_KEYS if fmt == "tapvid-kinetics" else TRACK_KEYS
    allowed = required | ({"video_id"} if fmt == "tapvid-rgb-stacking" else set())
    missing, unexpected = required - set(record), set(record) - allowed
    if missing:
        raise TapVidFormatError(f"{where}: missing keys {sorted(missing)}")
    if unexpected:
        raise TapVidFormatError(
            f"{where}: unexpected keys {sorted(map(str, unexpected))}; {fmt} has {sorted(allowed)}"
        )
    if "video_id" in record and not isinstance(record["video_id"], str):
        raise TapVidFormatError(
            f"{where}: 'video_id' must be a str, got {type(record['video_id']).__name__}"
        )
    if fmt == "tapvid-kinetics":
        frames = decode_jpeg_frames(record["video"], where)
    else:
        frames = record["video"]
        check_frames(frames, where)
    check_tracks(record["points"], record["occluded"], len(frames), where)
    return frames, record["points"].astype(np.float32, copy=False), record["occluded"]


def load_pickle(path: Path) -> Any:
    """Unpickle ``path`` with the restricted unpickler (``safe_pickle``), turning every
    failure into ``TapVidFormatError``."""
    with open(path, "rb") as f:
        try:
            data = safe_pickle.load(f)
        except TapVidFormatError as error:
            raise TapVidFormatError(f"{path}: cannot unpickle: {error}") from error
        except Exception as error:  # unpickling fails in arbitrary ways; all mean "bad file"
            raise TapVidFormatError(
                f"{path}: cannot unpickle ({type(error).__name__}: {error}); "
                "the file is truncated or not a TAP-Vid pickle"
            ) from error
        trailing = f.read(1)
    if trailing:
        raise TapVidFormatError(f"{path}: unexpected data after the end of the pickle")
    return data


def kinetics_shards(folder: Path) -> list[Path]:
    """The shard files of a kinetics folder, in index order; checks that none is missing."""
    if not folder.is_dir():
        raise TapVidFormatError(f"{folder}: a tapvid-kinetics dataset is a folder of shards")
    found = {}
    for child in folder.iterdir():
        match = SHARD_PATTERN.match(child.name)
        if match:
            found[child] = (int(match.group(1)), int(match.group(2)))
    if not found:
        raise TapVidFormatError(f"{folder}: no shard files named like {shard_name(0, 10)}")
    totals = {total for _, total in found.values()}
    if len(totals) != 1:
        raise TapVidFormatError(f"{folder}: shards disagree on the shard count: {sorted(totals)}")
    total = totals.pop()
    indices = {index for index, _ in found.values()}
    if indices != set(range(total)):
        missing = [shard_name(i, total) for i in sorted(set(range(total)) - indices)]
        extra = [shard_name(i, total) for i in sorted(indices - set(range(total)))]
        raise TapVidFormatError(
            f"{folder}: expected shards 0..{total - 1}; missing {missing}, unexpected {extra}"
        )
    return sorted(found, key=lambda p: found[p][0])


def read_dataset(path: str | Path, fmt: Format) -> Iterator[Video]:
    """Read and validate a TAP-Vid dataset, one video at a time.

    ``path`` is the pickle (davis, rgb-stacking) or the shard folder (kinetics). Yields
    ``(name, frames uint8 [T, H, W, 3], points float32 [N, T, 2] normalised (x, y),
    occluded bool [N, T])``. Raises ``TapVidFormatError`` naming the file, the video and
    the problem when the data breaks the format (rules: module docstring) — lazily, when
    the bad video (or file) is reached. Loading runs no code from the file (``safe_pickle``).
    """
    fmt = check_format(fmt)
    path = Path(path)
    if fmt == "tapvid-davis":
        data = load_pickle(path)
        if not isinstance(data, dict):
            raise TapVidFormatError(
                f"{path}: top level is a {type(data).__name__}, expected a dict name -> video"
            )
        for name, record in data.items():
            if not isinstance(name, str):
                raise TapVidFormatError(f"{path}: video name {name!r} is not a str")
            yield (name, *validate_video(record, fmt, f"{path}: video {name!r}"))
        return
    paths = kinetics_shards(path) if fmt == "tapvid-kinetics" else [path]
    for shard in paths:
        data = load_pickle(shard)
        if not isinstance(data, list):
            raise TapVidFormatError(
                f"{shard}: top level is a {type(data).__name__}, expected a list of videos"
            )
        for index, record in enumerate(data):
            where = f"{shard}: video {index}"
            frames, points, occluded = validate_video(record, fmt, where)
            yield record.get("video_id", str(index)), frames, points, occluded


def _kind(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"{value.dtype} array of shape {value.shape}"
    return type(value).__name__
