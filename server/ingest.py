"""Video ingest: check an upload, then decode it once into numbered JPEG frames.

Sources are video files PyAV can decode (mp4/H.264, webm/VP9, mov, mkv, avi, animated gif,
...) and zips of numbered images. ``probe`` runs while the upload request is open so that
obviously bad files get a 4xx and are never stored; ``decode_to_frames`` runs in the ingest
job. Frames are indexed by decode order, never by timestamp. The ingest warns (the video's
``warning``) where the frames decoded are fewer than the file says, and where single frames
look unlike the frames on either side while those look alike (``_Outliers``): a damaged
stretch of the file that the decoder concealed without an error, as in OpenCV's damaged
``Megamind_bugy.avi``.

Both work within :class:`Limits`, checked from headers before anything is decoded where
the file says (a zip entry's declared size, an image's or a stream's dimensions, a frame
count) and counted while decoding where it does not: a 2 MB zip that unpacks to gigabytes
or a PNG of 20000x20000 pixels is refused without being unpacked.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import time
import warnings
import zipfile
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import av
import cv2
import numpy as np
from PIL import Image

from server.config import Settings

VIDEO_SUFFIXES = {".mp4", ".m4v", ".webm", ".mov", ".mkv", ".avi", ".gif", ".mpg", ".mpeg", ".ts"}
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"}
CONTAINERS = {"mov", "mp4", "matroska", "webm", "avi", "gif", "mpeg", "mpegts", "ogg", "flv", "asf"}
ZIP_EXPANSION_LIMIT = 8  # a zip may unpack to at most this many times the upload limit
FPS_TOLERANCE = 0.05
"""The stated frame rate stands unless the timestamps' average differs by more than this."""
IMAGE_BYTES_PER_PIXEL = 8  # an image file may be at most this large per pixel (16-bit RGBA)
OUTLIER_FACTOR, OUTLIER_GREY = 2.0, 4.0
"""A frame is an outlier when it differs from both neighbours by more than ``OUTLIER_FACTOR``
times what they differ from each other plus ``OUTLIER_GREY`` grey levels (mean absolute
difference of 64-pixel-wide grey thumbnails). On ``Megamind_bugy.avi`` this finds its five
garbled frames (12-44 grey levels off the intact ``Megamind.avi``) and nothing on the intact
copy, ``vtest.avi``, ``tree.avi`` or four hard scenes; a cut to another shot is no outlier, a
one-frame flash is (``tests/server/test_ingest.py``)."""
OUTLIER_WIDTH = 64
OUTLIERS_LISTED = 10  # frames named in the warning; the rest are counted


@dataclass(frozen=True)
class Limits:
    """What one source may cost: ``max_bytes`` the upload limit (a zip unpacks to at most
    ``ZIP_EXPANSION_LIMIT`` times that), ``max_pixels`` width x height of a frame,
    ``max_decoded`` bytes of RGB decoded in all (frames x width x height x 3)."""

    max_bytes: int
    max_pixels: int
    max_decoded: int

    @classmethod
    def from_settings(cls, settings: Settings) -> Limits:
        return cls(
            max_bytes=settings.max_upload_mb * 2**20,
            max_pixels=int(settings.max_frame_megapixels * 1e6),
            max_decoded=int(settings.max_decoded_gib * 2**30),
        )

    def check_frame(self, width: int, height: int, what: str) -> None:
        """413 when a ``width x height`` frame is over ``max_pixels``."""
        if width * height > self.max_pixels:
            raise IngestError(
                413,
                f"{what} is {width}x{height} pixels, over the limit of "
                f"{self.max_pixels / 1e6:g} megapixels per frame",
            )

    def check_decoded(self, n_frames: int, width: int, height: int) -> None:
        """413 when ``n_frames`` frames of ``width x height`` decode to over ``max_decoded``."""
        if n_frames * width * height * 3 > self.max_decoded:
            raise IngestError(
                413,
                f"{n_frames} frames of {width}x{height} decode to more than the limit of "
                f"{self.max_decoded / 2**30:g} GiB",
            )


class IngestError(Exception):
    """A source that cannot be ingested; ``status`` is the HTTP status for the upload."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class SourceInfo:
    kind: str  # "video" | "images"
    width: int
    height: int
    frames_hint: int  # 0 when the container does not say


@dataclass(frozen=True)
class IngestResult:
    n_frames: int
    width: int
    height: int
    fps: float
    source_width: int
    source_height: int
    warning: str | None = None  # for the lead: the file gave fewer frames than it says it has
    stated_fps: float | None = None  # the file's own rate, where its timestamps disagree


def probe(path: Path, *, limits: Limits) -> SourceInfo:
    """Check that ``path`` is a decodable video or a safe zip of images within ``limits``;
    raise IngestError. Decodes at most one frame, after checking its size from headers."""
    if zipfile.is_zipfile(path):
        return _probe_zip(path, limits=limits)
    unsupported = IngestError(
        415,
        "unsupported file: expected a video (mp4, webm, mov, mkv, avi, gif, ...) "
        "or a zip of numbered images",
    )
    try:
        with av.open(str(path)) as container:
            if not CONTAINERS.intersection(container.format.name.split(",")):
                raise unsupported  # FFmpeg also reads text, images, ... as "video"
            if not container.streams.video:
                raise IngestError(422, "the file has no video stream")
            stream = container.streams.video[0]
            width, height = stream.codec_context.width, stream.codec_context.height
            limits.check_frame(width, height, "the video")  # 0x0 when the stream does not say
            for frame in container.decode(stream):
                limits.check_frame(frame.width, frame.height, "the video")
                limits.check_decoded(int(stream.frames or 0), frame.width, frame.height)
                return SourceInfo("video", frame.width, frame.height, int(stream.frames or 0))
    except IngestError:
        raise
    except (av.FFmpegError, UnicodeDecodeError, ValueError) as exc:
        if path.suffix.lower() in VIDEO_SUFFIXES:
            raise IngestError(422, f"the video could not be decoded: {_reason(exc)}") from exc
        raise unsupported from exc
    raise IngestError(422, "the video contains no frames")


def _reason(exc: Exception) -> str:
    """What went wrong, for the person who uploaded: FFmpeg's words without the file name
    (a path inside the server's media store is none of their business)."""
    return getattr(exc, "strerror", None) or type(exc).__name__


def _image_members(archive: zipfile.ZipFile, *, limits: Limits) -> list[zipfile.ZipInfo]:
    """The zip's image entries in frame order, after checking every name is safe and every
    declared size is within ``limits`` (``zipfile`` never unpacks more than that)."""
    members: list[tuple[int, str, zipfile.ZipInfo]] = []
    total = 0
    for info in archive.infolist():
        name = info.filename
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if name.startswith(("/", "\\")) or ".." in parts or re.match(r"^[A-Za-z]:", name):
            raise IngestError(400, f"zip entry {name!r} points outside the archive")
        if stat.S_ISLNK(info.external_attr >> 16):
            raise IngestError(400, f"zip entry {name!r} is a symbolic link")
        if info.is_dir() or parts[0] == "__MACOSX" or parts[-1].startswith("."):
            continue
        if PurePosixPath(name).suffix.lower() not in IMAGE_SUFFIXES:
            continue
        numbers = re.findall(r"\d+", PurePosixPath(name).stem)
        if not numbers:
            raise IngestError(422, f"image {name!r} has no frame number in its name")
        if info.file_size > IMAGE_BYTES_PER_PIXEL * limits.max_pixels:
            raise IngestError(
                413,
                f"image {name!r} unpacks to {info.file_size} bytes, more than an image of "
                f"{limits.max_pixels / 1e6:g} megapixels needs",
            )
        total += info.file_size
        members.append((int(numbers[-1]), name, info))
    if not members:
        raise IngestError(422, "the zip holds no images (png, jpg, bmp, tif, webp)")
    if total > ZIP_EXPANSION_LIMIT * limits.max_bytes:
        raise IngestError(413, "the zip unpacks to more than the upload limit allows")
    members.sort(key=lambda m: (m[0], m[1]))
    for (a, name_a, _), (b, name_b, _) in zip(members, members[1:], strict=False):
        if a == b:
            raise IngestError(422, f"images {name_a!r} and {name_b!r} have the same frame number")
    return [info for _, _, info in members]


def _probe_zip(path: Path, *, limits: Limits) -> SourceInfo:
    try:
        with zipfile.ZipFile(path) as archive:
            members = _image_members(archive, limits=limits)
            width, height = _image_size(archive, members[0], limits)
            limits.check_decoded(len(members), width, height)
            first = _decode_image(archive.read(members[0]), members[0].filename)
    except zipfile.BadZipFile as exc:
        raise IngestError(422, f"the zip is damaged: {exc}") from exc
    return SourceInfo("images", first.shape[1], first.shape[0], len(members))


def _image_size(archive: zipfile.ZipFile, info: zipfile.ZipInfo, limits: Limits) -> tuple[int, int]:
    """An image entry's ``(width, height)`` from its header (nothing decoded), within
    ``limits``; 422 when it is not an image Pillow recognises."""
    try:
        with archive.open(info) as data, warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(data) as image:
                width, height = image.size
    except Image.DecompressionBombError:  # over twice Pillow's own limit: far over ours
        raise IngestError(
            413,
            f"image {info.filename!r} is over the limit of "
            f"{limits.max_pixels / 1e6:g} megapixels per frame",
        ) from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise IngestError(422, f"image {info.filename!r} could not be decoded") from exc
    limits.check_frame(width, height, f"image {info.filename!r}")
    return width, height


def _decode_image(data: bytes, name: str) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise IngestError(422, f"image {name!r} could not be decoded")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


@dataclass
class _Decoding:
    """A video file being decoded: its frames, how many there should be (for progress),
    what the file states (frame rate, frame count: 0 when it does not say), and the
    timestamps of the first and last frame decoded so far."""

    frames: Iterator[np.ndarray]
    total: int
    fps: float | None
    stated_frames: int
    first_time: float | None = None
    last_time: float | None = None

    def timed_fps(self, n_frames: int) -> float | None:
        """The average frame rate of the timestamps, for ``n_frames`` decoded."""
        if n_frames < 2 or self.first_time is None or self.last_time is None:
            return None
        span = self.last_time - self.first_time
        return (n_frames - 1) / span if span > 0 else None


def _video_frames(path: Path, limits: Limits) -> _Decoding:
    container = av.open(str(path))
    stream = container.streams.video[0]
    stream.thread_type = "AUTO"
    rate = stream.average_rate or stream.guessed_rate
    stated = total = int(stream.frames or 0)
    if not total and stream.duration and rate:
        total = int(float(stream.duration * stream.time_base) * float(rate))

    def frames() -> Iterator[np.ndarray]:
        size: tuple[int, int] | None = None
        index = 0
        try:
            for frame in container.decode(stream):
                if size is None:
                    limits.check_frame(frame.width, frame.height, "the video")
                    size = (frame.width, frame.height)
                if frame.time is not None:
                    if decoding.first_time is None:
                        decoding.first_time = frame.time
                    decoding.last_time = frame.time
                yield frame.to_ndarray(width=size[0], height=size[1], format="rgb24")
                index += 1
        except av.FFmpegError as exc:
            raise IngestError(422, f"decoding failed after frame {index}: {_reason(exc)}") from exc
        finally:
            container.close()

    decoding = _Decoding(frames(), total, float(rate) if rate else None, stated)
    return decoding


def _zip_frames(path: Path, limits: Limits) -> tuple[Iterator[np.ndarray], int]:
    archive = zipfile.ZipFile(path)
    members = _image_members(archive, limits=limits)

    def frames() -> Iterator[np.ndarray]:
        first = None
        try:
            for info in members:
                size = _image_size(archive, info, limits)  # before decoding it
                first = first or size
                if size != first:
                    raise IngestError(
                        422,
                        f"image {info.filename!r} is {size[0]}x{size[1]}, "
                        f"the first image is {first[0]}x{first[1]}",
                    )
                yield _decode_image(archive.read(info), info.filename)
        finally:
            archive.close()

    return frames(), len(members)


def decode_to_frames(
    source: Path,
    out_dir: Path,
    *,
    max_height: int,
    max_frames: int,
    jpeg_quality: int,
    image_fps: float,
    limits: Limits,
    on_progress: Callable[[float], None] = lambda _: None,
) -> IngestResult:
    """Decode ``source`` into ``out_dir/000000.jpg ...``; written to ``out_dir.partial`` first.

    On any error (an exception from ``on_progress`` included, which is how a job stops a
    cancelled ingest) nothing is left at ``out_dir`` nor its partial folder, and
    IngestError says what went wrong.
    """
    partial = out_dir.with_name(out_dir.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.rmtree(out_dir, ignore_errors=True)
    partial.mkdir(parents=True)
    try:
        if zipfile.is_zipfile(source):
            frames, total = _zip_frames(source, limits)
            decoding = _Decoding(frames, total, image_fps, 0)
        else:
            decoding = _video_frames(source, limits)
        result, outliers = _write_frames(
            decoding.frames,
            partial,
            decoding.total,
            max_height,
            max_frames,
            jpeg_quality,
            limits,
            on_progress,
        )
        os.replace(partial, out_dir)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    n, stated = result["n_frames"], decoding.stated_frames
    notes: list[str] = []
    if stated and n != stated:
        notes.append(
            f"decoded {n} of the {stated} frames the file says it has (it may be truncated "
            "or damaged, or hold empty frames that repeat the one before); check the video "
            "before annotating it"
        )
    if outliers:
        named = ", ".join(map(str, outliers[:OUTLIERS_LISTED]))
        more = len(outliers) - OUTLIERS_LISTED
        which = (
            f"frame {named} looks"
            if len(outliers) == 1
            else f"frames {named}{f' and {more} more' if more > 0 else ''} look"
        )
        notes.append(
            f"{which} unlike the frames on either side (damaged in the file, or a flash); "
            "check them before annotating"
        )
    warning = "; ".join(notes) or None
    fps, stated_fps = decoding.fps, None
    timed = decoding.timed_fps(n)
    if timed is not None and (fps is None or abs(timed / fps - 1) > FPS_TOLERANCE):
        fps, stated_fps = timed, fps  # a variable frame rate: the timestamps' average
    return IngestResult(fps=fps or image_fps, stated_fps=stated_fps, warning=warning, **result)


def _write_frames(
    frames: Iterator[np.ndarray],
    folder: Path,
    total: int,
    max_height: int,
    max_frames: int,
    jpeg_quality: int,
    limits: Limits,
    on_progress: Callable[[float], None],
) -> tuple[dict[str, int], list[int]]:
    """Encode and write the frames; the sizes, and the frames that :class:`_Outliers` finds."""
    count = 0
    outliers = _Outliers()
    src_w = src_h = width = height = 0
    last_report = time.monotonic()
    for rgb in frames:
        if count == 0:
            src_h, src_w = rgb.shape[:2]
            scale = min(1.0, max_height / src_h)
            width, height = max(1, round(src_w * scale)), max(1, round(src_h * scale))
        if count >= max_frames:
            raise IngestError(422, f"the video is longer than {max_frames} frames")
        limits.check_decoded(count + 1, src_w, src_h)
        if (width, height) != (src_w, src_h):
            rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
        ok, data = cv2.imencode(
            ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
        )
        if not ok:
            raise IngestError(422, f"frame {count} could not be encoded")
        (folder / f"{count:06d}.jpg").write_bytes(data.tobytes())
        outliers.add(rgb)
        count += 1
        if time.monotonic() - last_report > 0.25:
            on_progress(min(0.99, count / total) if total else 0.5)
            last_report = time.monotonic()
    if count == 0:
        raise IngestError(422, "the video contains no frames")
    sizes = {
        "n_frames": count,
        "width": width,
        "height": height,
        "source_width": src_w,
        "source_height": src_h,
    }
    return sizes, outliers.frames


class _Outliers:
    """Frames, by index, that look unlike both neighbours while the neighbours look alike
    (:data:`OUTLIER_FACTOR`), from the last three frames' grey thumbnails."""

    def __init__(self) -> None:
        self.frames: list[int] = []
        self._recent: deque[np.ndarray] = deque(maxlen=3)
        self._count = 0

    def add(self, rgb: np.ndarray) -> None:
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        height = max(1, round(OUTLIER_WIDTH * grey.shape[0] / grey.shape[1]))
        thumb = cv2.resize(grey, (OUTLIER_WIDTH, height), interpolation=cv2.INTER_AREA)
        self._recent.append(thumb.astype(np.float32))
        self._count += 1
        if len(self._recent) == 3:
            before, frame, after = self._recent
            apart = float(np.abs(after - before).mean())
            unlike = min(float(np.abs(frame - before).mean()), float(np.abs(frame - after).mean()))
            if unlike > OUTLIER_FACTOR * apart + OUTLIER_GREY:
                self.frames.append(self._count - 2)
