"""Ingest without the server: every container we promise decodes frame-exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.ingest import IngestError, Limits, decode_to_frames, probe
from tests.media_samples import decode_jpeg, make_frames, png, write_png_zip, write_video, zip_bytes

FRAMES = make_frames(10, 48, 64)
LIMIT = 50 * 2**20
LIMITS = Limits(max_bytes=LIMIT, max_pixels=40_000_000, max_decoded=2**30)


def _decode(source: Path, out: Path, **kwargs: object):  # noqa: ANN202
    options = dict(max_height=1080, max_frames=1000, jpeg_quality=95, image_fps=25.0, limits=LIMITS)
    options.update(kwargs)
    return decode_to_frames(source, out, **options)  # type: ignore[arg-type]


def _assert_frames_match(folder: Path, frames: np.ndarray, tolerance: float) -> None:
    stored = [decode_jpeg(p.read_bytes()) for p in sorted(folder.glob("*.jpg"))]
    assert len(stored) == len(frames)
    for t, image in enumerate(stored):
        errors = [np.abs(image.astype(int) - f.astype(int)).mean() for f in frames]
        assert errors[t] < tolerance, f"frame {t} differs from its source by {errors[t]:.1f}"
        assert int(np.argmin(errors)) == t, (
            f"stored frame {t} looks like source {np.argmin(errors)}"
        )


@pytest.mark.parametrize(
    ("suffix", "codec", "pix_fmt", "tolerance"),
    [
        (".mp4", "libx264", "yuv420p", 6),
        (".webm", "libvpx-vp9", "yuv420p", 8),
        (".mov", "libx264", "yuv420p", 6),
        (".mkv", "libx264", "yuv420p", 6),
        (".avi", "mpeg4", "yuv420p", 12),
        (".gif", "gif", "rgb8", 40),
    ],
)
def test_containers_decode_frame_exact(
    tmp_path: Path, suffix: str, codec: str, pix_fmt: str, tolerance: float
) -> None:
    source = write_video(FRAMES, tmp_path / f"clip{suffix}", codec=codec, pix_fmt=pix_fmt)
    info = probe(source, limits=LIMITS)
    assert (info.kind, info.width, info.height) == ("video", 64, 48)
    result = _decode(source, tmp_path / "frames")
    assert (result.n_frames, result.width, result.height) == (10, 64, 48)
    assert result.fps == pytest.approx(25, rel=0.05)
    _assert_frames_match(tmp_path / "frames", FRAMES, tolerance)
    assert not (tmp_path / "frames.partial").exists()


def test_zip_of_pngs_sorted_by_frame_number(tmp_path: Path) -> None:
    # names out of lexical order: 2 < 10 numerically
    entries = {f"seq/frame_{t}.png": png(FRAMES[t]) for t in (10 - 1 - i for i in range(10))}
    (tmp_path / "frames.zip").write_bytes(zip_bytes(entries))
    result = _decode(tmp_path / "frames.zip", tmp_path / "frames", image_fps=30.0)
    assert (result.n_frames, result.fps) == (10, 30.0)
    _assert_frames_match(tmp_path / "frames", FRAMES, 2)


def test_tall_video_is_scaled_to_the_maximum_height(tmp_path: Path) -> None:
    source = write_png_zip(make_frames(3, 96, 128), tmp_path / "big.zip")
    result = _decode(source, tmp_path / "frames", max_height=48)
    assert (result.width, result.height, result.source_width, result.source_height) == (
        64,
        48,
        128,
        96,
    )
    assert decode_jpeg((tmp_path / "frames" / "000000.jpg").read_bytes()).shape == (48, 64, 3)


@pytest.mark.parametrize(
    ("entries", "status", "message"),
    [
        ({"../evil.png": png(FRAMES[0])}, 400, "outside the archive"),
        ({"/abs/0001.png": png(FRAMES[0])}, 400, "outside the archive"),
        ({"readme.txt": b"hello"}, 422, "no images"),
        ({"a.png": png(FRAMES[0])}, 422, "no frame number"),
        ({"1.png": png(FRAMES[0]), "01.png": png(FRAMES[1])}, 422, "same frame number"),
        ({"1.png": b"not a png"}, 422, "could not be decoded"),
    ],
)
def test_bad_zips_are_refused(
    tmp_path: Path, entries: dict[str, bytes], status: int, message: str
) -> None:
    path = tmp_path / "bad.zip"
    path.write_bytes(zip_bytes(entries))
    with pytest.raises(IngestError) as info:
        probe(path, limits=LIMITS)
    assert info.value.status == status and message in info.value.message


def test_zip_with_mixed_sizes_fails_and_leaves_nothing(tmp_path: Path) -> None:
    entries = {"0.png": png(FRAMES[0]), "1.png": png(make_frames(1, 32, 32)[0])}
    (tmp_path / "mixed.zip").write_bytes(zip_bytes(entries))
    with pytest.raises(IngestError, match="the first image is 64x48"):
        _decode(tmp_path / "mixed.zip", tmp_path / "frames")
    assert not (tmp_path / "frames").exists() and not (tmp_path / "frames.partial").exists()


def test_unsupported_corrupt_and_truncated_files(tmp_path: Path) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("just some text, not a video\n" * 10)
    with pytest.raises(IngestError) as info:
        probe(text, limits=LIMITS)
    assert info.value.status == 415

    good = write_video(FRAMES, tmp_path / "clip.mp4").read_bytes()
    corrupt = tmp_path / "corrupt.mp4"
    corrupt.write_bytes(good[: len(good) // 3])
    with pytest.raises(IngestError) as info:
        probe(corrupt, limits=LIMITS)
    assert info.value.status == 422 and "could not be decoded" in info.value.message


def test_too_many_frames(tmp_path: Path) -> None:
    source = write_png_zip(FRAMES, tmp_path / "f.zip")
    with pytest.raises(IngestError, match="longer than 5 frames"):
        _decode(source, tmp_path / "frames", max_frames=5)
    assert not (tmp_path / "frames").exists()


@pytest.fixture(scope="module")
def opencv_clips() -> Path:
    """Debian's opencv-doc example clips, real footage (fetched once into build/)."""
    import os
    import subprocess

    from benchmarks.opencv_doc import examples

    try:
        return examples()
    except (OSError, subprocess.CalledProcessError, StopIteration) as exc:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"Debian's opencv-doc could not be fetched here ({exc}); CI fetches it")


def _small_grey(folder: Path) -> np.ndarray:
    """The stored frames, grey and a quarter of the size, as float32 ``[T, h, w]``."""
    return np.stack([decode_jpeg(p.read_bytes())[::4, ::4].mean(axis=2)
                     for p in sorted(folder.glob("*.jpg"))]).astype(np.float32)  # fmt: skip


def test_real_clips_are_stored_in_display_order_and_damaged_frames_are_named(
    opencv_clips: Path, tmp_path: Path
) -> None:
    # Megamind.avi packs B-frames the old DivX way, so its timestamps come out of order (88
    # of 270 go backwards); Megamind_bugy.avi is OpenCV's deliberately damaged copy of it,
    # which decodes without an error, five of its frames garbled.
    from benchmarks.opencv_doc import decoded

    truth = decoded(opencv_clips / "Megamind.avi", 0, 269)[:, ::4, ::4].mean(axis=3)
    limits = Limits(max_bytes=2**28, max_pixels=40_000_000, max_decoded=2**34)
    garbled = [40, 75, 95, 100, 115]
    for name, damaged in (("Megamind.avi", []), ("Megamind_bugy.avi", garbled)):
        result = _decode(opencv_clips / name, tmp_path / name, limits=limits)
        assert (result.n_frames, result.width, result.height) == (270, 720, 528)
        if damaged:
            assert result.warning is not None
            assert "frames 40, 75, 95, 100, 115 look unlike the frames on" in result.warning
        else:
            assert result.warning is None
        stored = _small_grey(tmp_path / name)
        errors = np.abs(stored - truth).mean(axis=(1, 2))
        assert set(np.flatnonzero(errors > 12)) == set(damaged), (name, errors.round(1))
        if damaged:
            continue  # its other frames are near the intact ones, a few repeat a neighbour
        # Each stored frame is the clip's frame of its own index, not one of its neighbours.
        for t in range(len(stored)):
            near = range(max(t - 2, 0), min(t + 3, len(stored)))
            nearest = min(near, key=lambda s: float(np.abs(stored[t] - truth[s]).mean()))
            assert nearest == t, (name, t)
    result = _decode(opencv_clips / "vtest.avi", tmp_path / "vtest", limits=limits)
    assert (result.n_frames, result.warning) == (795, None)
    # tree.avi's header counts 444 frames, of which 68 hold pictures: said, but no outlier.
    result = _decode(opencv_clips / "tree.avi", tmp_path / "tree", limits=limits)
    assert result.n_frames == 68 and result.warning is not None
    assert (
        result.warning.startswith("decoded 68 of the 444 frames") and "unlike" not in result.warning
    )


def test_a_frame_unlike_both_neighbours_is_named_and_a_cut_is_not(tmp_path: Path) -> None:
    from scenes.gentle import make_video
    from scenes.hard import EVAL_SEEDS
    from scenes.hard import make_video as make_hard

    first, second = make_video(1, 12, 96, 128).frames, make_video(2, 12, 96, 128).frames
    cut = np.concatenate([first, second])  # a cut to another shot at frame 12
    result = _decode(write_video(cut, tmp_path / "cut.mp4"), tmp_path / "cut")
    assert result.n_frames == 24 and result.warning is None
    for seed in EVAL_SEEDS[:4]:  # fast pans, shake, blur, an exposure step: no outlier
        shaken = make_hard(seed, 40, 180, 320).frames
        result = _decode(write_video(shaken, tmp_path / f"hard{seed}.mp4"), tmp_path / "hard")
        assert result.warning is None, (seed, result.warning)
    flashed = cut.copy()
    flashed[5] = 255 - flashed[5]  # one frame unlike both neighbours
    flashed[18] = np.random.default_rng(0).integers(0, 256, flashed[18].shape, np.uint8)
    result = _decode(write_video(flashed, tmp_path / "flash.mp4"), tmp_path / "flash")
    assert result.warning is not None and result.warning.startswith(
        "frames 5, 18 look unlike the frames on either side"
    ), result.warning
