"""Small source videos for tests, made here: frames with known content, written as files."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import av
import cv2
import numpy as np


def make_frames(n: int = 12, height: int = 48, width: int = 64) -> np.ndarray:
    """``[n, H, W, 3]`` uint8: a smooth gradient with a bright square moving 2 px per frame,
    and a per-frame grey level in the bottom rows, so every frame is told apart."""
    y, x = np.mgrid[0:height, 0:width]
    frames = np.empty((n, height, width, 3), np.uint8)
    for t in range(n):
        frame = np.stack(
            [x * 255 // max(1, width - 1), y * 255 // max(1, height - 1), np.full_like(x, 60)],
            axis=-1,
        ).astype(np.uint8)
        x0 = (4 + 2 * t) % max(1, width - 12)
        frame[10:22, x0 : x0 + 12] = 255
        frame[-8:, :] = (t * 197) % 256
        frames[t] = frame
    return frames


def write_video(
    frames: np.ndarray, path: Path, codec: str = "libx264", fps: int = 25, pix_fmt: str = "yuv420p"
) -> Path:
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.width, stream.height = frames.shape[2], frames.shape[1]
        stream.pix_fmt = pix_fmt
        if codec == "libx264":
            stream.options = {"crf": "12"}
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def write_long_video(path: Path, n: int = 400) -> Path:
    """``n`` frames of 640x480 noise moving 3 px per frame, encoded fast: an ingest that
    takes seconds, long enough to be cut off in the middle."""
    base = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 640, 480, "yuv420p"
        stream.options = {"preset": "ultrafast"}
        for i in range(n):
            frame = av.VideoFrame.from_ndarray(np.roll(base, 3 * i, axis=1), format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def write_png_zip(frames: np.ndarray, path: Path, pattern: str = "frames/img_{:04d}.png") -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for t, frame in enumerate(frames):
            ok, data = cv2.imencode(".png", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            assert ok
            archive.writestr(pattern.format(t), data.tobytes())
    return path


def zip_bytes(entries: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def png(frame: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    assert ok
    return data.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None, "not a decodable image"
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
