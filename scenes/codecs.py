"""Lossy video codecs for synthetic frames: write a file a user could upload, or round-trip
frames through an encoder and decoder in memory (what footage looks like after compression).

Three codecs through PyAV, all yuv420p (so height and width must be even): ``h264``
(libx264 in mp4, the common case), ``vp9`` (libvpx-vp9 in webm) and ``mpeg4`` (MPEG-4
part 2, the Xvid/DivX family, in avi). ``quality`` is x264's or libvpx's constant rate factor,
or for ``mpeg4`` the bit rate in bits per pixel per frame; ``None`` takes a default that
looks like ordinary consumer footage, visibly compressed but not blocky. Encoders run with
one thread and x264 without its assembly (with it, the same frames encoded to different
bytes in different processes on the same machine), so the output is the same bytes on
any machine with the same libraries.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import BinaryIO

import av
import numpy as np


@dataclass(frozen=True)
class Codec:
    """How one codec is written: container format and suffix, encoder, default quality."""

    container: str
    suffix: str
    encoder: str
    default_quality: float


CODECS: dict[str, Codec] = {
    "h264": Codec("mp4", ".mp4", "libx264", 23),
    "vp9": Codec("webm", ".webm", "libvpx-vp9", 33),
    "mpeg4": Codec("avi", ".avi", "mpeg4", 0.25),
}


def _encode(
    frames: Iterable[np.ndarray],
    target: str | BinaryIO,
    codec: str,
    quality: float | None,
    fps: float,
) -> None:
    spec = CODECS[codec]
    q = spec.default_quality if quality is None else quality
    with av.open(target, mode="w", format=spec.container) as container:
        stream = container.add_stream(spec.encoder, rate=Fraction(fps).limit_denominator(1001))
        stream.pix_fmt = "yuv420p"
        stream.codec_context.thread_count = 1
        started = False
        for frame in frames:
            if not started:
                height, width = frame.shape[:2]
                if height % 2 or width % 2:
                    raise ValueError(f"yuv420p needs even dimensions, got {width}x{height}")
                stream.width, stream.height = width, height
                if codec == "h264":
                    stream.options = {"crf": f"{q:g}", "preset": "veryfast", "x264-params": "asm=0"}
                elif codec == "vp9":
                    stream.options = {"crf": f"{q:g}", "b": "0", "deadline": "good",
                                      "cpu-used": "5", "row-mt": "0"}  # fmt: skip
                else:
                    stream.bit_rate = int(q * width * height * fps)
                started = True
            image = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            container.mux(stream.encode(image))
        if not started:
            raise ValueError("no frames to encode")
        container.mux(stream.encode(None))


def write_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    codec: str = "h264",
    quality: float | None = None,
    fps: float = 25.0,
) -> Path:
    """Encode uint8 RGB frames ``[H, W, 3]`` with ``codec`` (a key of :data:`CODECS`) into
    ``path``, whose suffix is replaced by the codec's container's; returns the path written."""
    target = Path(path).with_suffix(CODECS[codec].suffix)
    with target.open("wb") as handle:
        _encode(frames, handle, codec, quality, fps)
    return target


def decode_video(source: str | Path | bytes) -> np.ndarray:
    """Every frame of a video file (or its bytes) as uint8 RGB ``[T, H, W, 3]``."""
    handle = io.BytesIO(source) if isinstance(source, bytes) else str(source)
    with av.open(handle) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


def round_trip(
    frames: Iterable[np.ndarray], codec: str = "h264", quality: float | None = None
) -> np.ndarray:
    """``frames`` encoded with ``codec`` and decoded again, uint8 RGB ``[T, H, W, 3]``."""
    buffer = io.BytesIO()
    _encode(frames, buffer, codec, quality, 25.0)
    return decode_video(buffer.getvalue())
