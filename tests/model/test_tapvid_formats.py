"""TAP-Vid pickles: round trips through the writers and the reader, the fill rule, the
streaming bound, and every kind of bad pickle the reader must name."""

import pickle
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest

from model.tapvid.errors import TapVidFormatError
from model.tapvid.formats import COORD_TOLERANCE, read_dataset
from model.tapvid.writers import (
    WRITERS,
    DavisWriter,
    KineticsWriter,
    RgbStackingWriter,
    _PickleStream,
    fill_occluded,
)

W, H, T = 48, 32, 6
ARRAY_FORMATS = ["tapvid-davis", "tapvid-rgb-stacking"]


def _frames(seed: int = 0) -> np.ndarray:
    """Smooth RGB frames uint8 [T, H, W, 3] (smooth, so JPEG error stays small)."""
    y, x = np.mgrid[0:H, 0:W]
    t = np.arange(T)[:, None, None]
    channels = [x * 4 + t * 3 + seed, y * 6 + t, np.full_like(x * t, 100 + 20 * seed)]
    return np.stack(channels, axis=-1).clip(0, 255).astype(np.uint8)


def _tracks():
    """Three tracks in pixels: one always visible, one with gaps (NaN there), one never."""
    points = np.stack(
        [np.linspace(0, W, T), np.linspace(H, 0, T)], axis=-1
    )  # corner to corner, exactly on the image border at both ends
    points = np.stack([points, points * 0.5 + 3, points * 0.25])  # [3, T, 2]
    occluded = np.zeros((3, T), bool)
    occluded[1, [0, 3, 4]] = True
    occluded[2] = True
    points[1, occluded[1]] = np.nan  # the server sends null (NaN) where occluded
    points[2] = np.nan
    return points, occluded


def _write(fmt, path, videos, **kwargs):
    with WRITERS[fmt](path, **kwargs) as writer:
        for name, frames, resolution in videos:
            points, occluded = _tracks()
            writer.add(name, frames, points, occluded, W, H, resolution=resolution)


def _expected_points():
    points, occluded = _tracks()
    return fill_occluded(points / [W, H], occluded).astype(np.float32), occluded


@pytest.mark.parametrize("fmt", ARRAY_FORMATS)
def test_array_formats_round_trip_exactly_at_native(tmp_path, fmt):
    path = tmp_path / "out.pkl"
    # frames as an array for one video, as a generator for the other
    _write(fmt, path, [("bear", _frames(0), "native"), ("cows", iter(_frames(1)), "native")])
    videos = list(read_dataset(path, fmt))
    assert [v[0] for v in videos] == ["bear", "cows"]
    points, occluded = _expected_points()
    for (_, frames, got_points, got_occluded), seed in zip(videos, (0, 1), strict=True):
        np.testing.assert_array_equal(frames, _frames(seed))
        assert got_points.dtype == np.float32
        np.testing.assert_array_equal(got_points, points)
        np.testing.assert_array_equal(got_occluded, occluded)
    visible = ~occluded
    raw, _ = _tracks()
    np.testing.assert_allclose(points[visible], (raw / [W, H])[visible], rtol=1e-6)
    assert points[0, 0].tolist() == [0, 1] and points[0, -1].tolist() == [1, 0]  # corners


@pytest.mark.parametrize("fmt", ARRAY_FORMATS)
def test_array_formats_at_256_resize_with_inter_area_and_keep_points(tmp_path, fmt):
    path = tmp_path / "out.pkl"
    _write(fmt, path, [("bear", _frames(0), 256)])
    ((_, frames, points, _),) = read_dataset(path, fmt)
    expected = [cv2.resize(f, (256, 256), interpolation=cv2.INTER_AREA) for f in _frames(0)]
    np.testing.assert_array_equal(frames, np.stack(expected))
    np.testing.assert_array_equal(points, _expected_points()[0])


def test_the_pickles_have_exactly_the_published_structure(tmp_path):
    _write("tapvid-davis", tmp_path / "d.pkl", [("bear", _frames(), 256)])
    _write("tapvid-rgb-stacking", tmp_path / "r.pkl", [("ep0", _frames(), 256)])
    _write("tapvid-kinetics", tmp_path / "k", [("yt1", _frames(), 256)], n_shards=1)
    with open(tmp_path / "d.pkl", "rb") as f:
        davis = pickle.load(f)
    with open(tmp_path / "r.pkl", "rb") as f:
        (stacking,) = pickle.load(f)
    with open(tmp_path / "k" / "0000_of_0001.pkl", "rb") as f:
        (kinetics,) = pickle.load(f)
    with open(tmp_path / "d.pkl", "rb") as f:  # the pure-Python unpickler agrees
        np.testing.assert_array_equal(
            pickle._Unpickler(f).load()["bear"]["video"], davis["bear"]["video"]
        )
    assert list(davis) == ["bear"]
    assert set(davis["bear"]) == {"video", "points", "occluded"}
    assert set(stacking) == {"video", "points", "occluded", "video_id"}
    assert set(kinetics) == {"video", "points", "occluded", "video_id"}
    for record in (davis["bear"], stacking):
        assert record["video"].dtype == np.uint8 and record["video"].shape == (T, 256, 256, 3)
    for record in (davis["bear"], stacking, kinetics):
        assert record["points"].dtype == np.float32 and record["points"].shape == (3, T, 2)
        assert record["occluded"].dtype == np.bool_ and record["occluded"].shape == (3, T)
    assert kinetics["video_id"] == "yt1" and stacking["video_id"] == "ep0"
    assert kinetics["video"].dtype == object and kinetics["video"].shape == (T,)
    assert all(isinstance(b, bytes) and b[:2] == b"\xff\xd8" for b in kinetics["video"])


@pytest.mark.parametrize("resolution", ["native", 256])
def test_kinetics_round_trip_within_jpeg_tolerance(tmp_path, resolution):
    _write("tapvid-kinetics", tmp_path / "k", [("yt1", _frames(), resolution)], n_shards=1)
    ((name, frames, points, occluded),) = read_dataset(tmp_path / "k", "tapvid-kinetics")
    assert name == "yt1"
    original = _frames()
    if resolution == 256:
        original = np.stack(
            [cv2.resize(f, (256, 256), interpolation=cv2.INTER_AREA) for f in original]
        )
    assert frames.shape == original.shape
    error = np.abs(frames.astype(int) - original)
    assert error.mean() < 1.5 and error.max() < 16
    # the reader gives exactly the decoded JPEG that was stored
    with open(tmp_path / "k" / "0000_of_0001.pkl", "rb") as f:
        (record,) = pickle.load(f)
    decoded = [cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR) for b in record["video"]]
    np.testing.assert_array_equal(frames, np.stack(decoded)[..., ::-1])
    np.testing.assert_array_equal(points, _expected_points()[0])
    np.testing.assert_array_equal(occluded, _expected_points()[1])


def test_kinetics_deals_videos_round_robin_over_the_shards(tmp_path):
    folder = tmp_path / "k"
    videos = [(f"v{i}", _frames(i), 256) for i in range(3)]
    _write("tapvid-kinetics", folder, videos, n_shards=4)
    assert sorted(p.name for p in folder.iterdir()) == [f"000{i}_of_0004.pkl" for i in range(4)]
    with open(folder / "0003_of_0004.pkl", "rb") as f:
        assert pickle.load(f) == []
    assert [v[0] for v in read_dataset(folder, "tapvid-kinetics")] == ["v0", "v1", "v2"]
    _write("tapvid-kinetics", folder, videos[:1], n_shards=4)  # same count: overwritten
    assert [v[0] for v in read_dataset(folder, "tapvid-kinetics")] == ["v0"]
    with pytest.raises(FileExistsError, match="0000_of_0004.pkl"):
        KineticsWriter(folder, n_shards=2)
    with pytest.raises(ValueError, match="n_shards"):
        KineticsWriter(tmp_path / "other", n_shards=0)


def test_fill_rule_holds_the_nearest_visible_position_earlier_on_ties():
    occluded = np.array([[1, 1, 0, 1, 1, 1, 0, 1], [1] * 8], bool)
    points = np.full((2, 8, 2), np.nan)
    points[0, 2] = (0.2, 0.3)
    points[0, 6] = (0.6, 0.7)
    filled = fill_occluded(points, occluded)
    a, b = [0.2, 0.3], [0.6, 0.7]
    # frame 4 is 2 frames from both visible frames: the earlier one wins
    assert filled[0].tolist() == [a, a, a, a, a, b, b, b]
    assert filled[1].tolist() == [[0, 0]] * 8  # never visible
    assert not np.isnan(filled).any()


def test_davis_writer_holds_about_one_video_at_a_time(tmp_path):
    """Writing 10 videos must not need memory for all of them (tracemalloc sees numpy)."""
    big = np.zeros((20, 256, 256, 3), np.uint8)  # 3.9 MB per video
    points, occluded = np.full((1, 20, 2), 5.0), np.zeros((1, 20), bool)
    tracemalloc.start()
    try:
        with DavisWriter(tmp_path / "big.pkl") as writer:
            for i in range(10):
                writer.add(f"v{i}", (frame + i for frame in big), points, occluded, 256, 256)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * big.nbytes  # measured about 2x; all ten videos would be 10x
    videos = read_dataset(tmp_path / "big.pkl", "tapvid-davis")
    assert [int(v[1][0, 0, 0, 0]) for v in videos] == list(range(10))


@pytest.mark.parametrize("fmt", ["tapvid-davis", "tapvid-rgb-stacking", "tapvid-kinetics"])
def test_bad_input_to_a_writer_is_refused_and_writes_nothing(tmp_path, fmt):
    points, occluded = _tracks()
    frames = _frames()
    path = tmp_path / "out"
    writer = WRITERS[fmt](path)
    bad_points = points.copy()
    bad_points[0, 2] = (W * 1.01, 0)
    nan_points = points.copy()
    nan_points[0, 1] = np.nan  # a visible frame
    cases = [
        (dict(points_px=bad_points), "outside the image"),
        (dict(points_px=nan_points), "non-finite"),
        (dict(points_px=points[:, :, :1]), r"\[N, T, 2\]"),
        (dict(occluded=occluded.astype(int)), "occluded must be bool"),
        (dict(frames=frames[:, :, :-1]), "frame 0 is uint8"),
        (dict(frames=frames.astype(np.float32)), "expected uint8"),
        (dict(frames=frames[:-1]), "5 frames but the tracks have 6"),
        (dict(frames=iter([])), "no frames"),
        (dict(name=""), "non-empty str"),
        (dict(width=0), "frame size"),
    ]
    good = dict(name="v", frames=frames, points_px=points, occluded=occluded, width=W, height=H)
    for change, message in cases:
        with pytest.raises(TapVidFormatError, match=message):
            writer.add(**{**good, **change})
    with pytest.raises(ValueError, match="resolution"):
        writer.add(**good, resolution=128)
    writer.add(**good)
    with pytest.raises(TapVidFormatError, match="already added"):
        writer.add(**good)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.add(**good)
    assert [v[0] for v in read_dataset(path, fmt)] == ["v"]  # only the good video


def test_an_exception_in_the_with_block_leaves_no_files(tmp_path):
    points, occluded = _tracks()
    with pytest.raises(KeyError):
        with RgbStackingWriter(tmp_path / "r.pkl") as writer:
            writer.add("v", _frames(), points, occluded, W, H)
            raise KeyError("export cancelled")
    with pytest.raises(KeyError):
        with KineticsWriter(tmp_path / "k", n_shards=3):
            raise KeyError("export cancelled")
    assert [p.name for p in tmp_path.iterdir()] == ["k"]
    assert list((tmp_path / "k").iterdir()) == []


def test_a_failure_while_writing_discards_the_dataset(tmp_path, monkeypatch):
    def disk_full(self, value):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_PickleStream, "append", disk_full)
    points, occluded = _tracks()
    writer = RgbStackingWriter(tmp_path / "r.pkl")
    with pytest.raises(OSError, match="No space"):
        writer.add("v", _frames(), points, occluded, W, H)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError, match="closed"):
        writer.add("v", _frames(), points, occluded, W, H)


# --- the reader on bad pickles ------------------------------------------------------


def _record(fmt="tapvid-davis"):
    points, occluded = _expected_points()
    record = {"video": _frames(), "points": points, "occluded": occluded}
    if fmt == "tapvid-kinetics":
        record["video"] = np.array(
            [cv2.imencode(".jpg", f)[1].tobytes() for f in _frames()], dtype=object
        )
        record["video_id"] = "yt1"
    return record


def _dump(path: Path, data) -> Path:
    with open(path, "wb") as f:
        pickle.dump(data, f)
    return path


def _read_all(path, fmt):
    return list(read_dataset(path, fmt))


def _changed(**changes):
    record = _record()
    record.update(changes)
    return {k: v for k, v in record.items() if v is not None}


def _points_with(index, value):
    points = _record()["points"].copy()
    points[index] = value
    return points


BAD_DAVIS_RECORDS = [
    (_changed(occluded=None), r"missing keys \['occluded'\]"),
    (_changed(occlusion=np.zeros((3, T), bool)), r"unexpected keys \['occlusion'\]"),
    (_changed(video=_frames().astype(np.float32)), "'video' must be a uint8 array"),
    (_changed(video=_frames()[..., 0]), "'video' has shape"),
    (_changed(video=_frames()[:0]), "'video' has shape"),
    (_changed(video=_frames().tolist()), "'video' must be a uint8 array, got list"),
    (_changed(points=_record()["points"].astype(np.int32)), "'points' must be a float32"),
    (_changed(points=_record()["points"][:, :-1]), r"'points' has shape \(3, 5, 2\)"),
    (_changed(points=_record()["points"][..., :1]), "expected \\[N, 6, 2\\]"),
    (_changed(occluded=_record()["occluded"].astype(np.uint8)), "'occluded' must be a bool"),
    (_changed(occluded=_record()["occluded"][:2]), "'occluded' has shape"),
    (_changed(points=_points_with((0, 1, 0), np.nan)), "non-finite.*track 0, frame 1"),
    (_changed(points=_points_with((2, 4, 1), np.inf)), "non-finite.*track 2, frame 4"),
    (_changed(points=_points_with((0, 3, 0), 1.01)), "outside the image.*track 0, frame 3"),
    (_changed(points=_points_with((1, 1, 1), -0.01)), "outside the image.*track 1, frame 1"),
]


@pytest.mark.parametrize(("record", "message"), BAD_DAVIS_RECORDS)
def test_reader_names_what_is_wrong_with_a_video(tmp_path, record, message):
    path = _dump(tmp_path / "bad.pkl", {"good": _record(), "bad": record})
    videos = read_dataset(path, "tapvid-davis")
    assert next(videos)[0] == "good"  # errors come when the bad video is reached
    with pytest.raises(TapVidFormatError, match=message) as error:
        next(videos)
    assert "video 'bad'" in str(error.value) and "bad.pkl" in str(error.value)
    # the same record inside an RGB-Stacking list
    path = _dump(tmp_path / "bad_list.pkl", [record])
    with pytest.raises(TapVidFormatError, match=message):
        _read_all(path, "tapvid-rgb-stacking")


def test_reader_tolerance_and_occluded_points(tmp_path):
    points = _points_with((0, 3, 0), 1 + COORD_TOLERANCE / 2)  # visible, within tolerance
    occluded = _record()["occluded"]
    points[1, occluded[1]] = 7.0  # occluded frames: any finite value is accepted
    path = _dump(tmp_path / "ok.pkl", {"v": _changed(points=points.astype(np.float64))})
    ((_, _, got, _),) = read_dataset(path, "tapvid-davis")
    assert got.dtype == np.float32  # float64 is accepted and converted
    np.testing.assert_array_equal(got, points.astype(np.float32))


def test_reader_rejects_wrong_top_level_types_and_names(tmp_path):
    cases = [
        ("tapvid-davis", [_record()], "top level is a list, expected a dict"),
        ("tapvid-davis", {3: _record()}, "video name 3 is not a str"),
        ("tapvid-davis", {"v": [1, 2]}, "video 'v': is a list, expected a dict"),
        ("tapvid-rgb-stacking", {"v": _record()}, "top level is a dict, expected a list"),
        ("tapvid-rgb-stacking", [{**_record(), "video_id": 7}], "'video_id' must be a str"),
        ("tapvid-rgb-stacking", [{**_record(), "name": "x"}], r"unexpected keys \['name'\]"),
    ]
    for fmt, data, message in cases:
        with pytest.raises(TapVidFormatError, match=message):
            _read_all(_dump(tmp_path / "bad.pkl", data), fmt)
    with pytest.raises(ValueError, match="unknown TAP-Vid format"):
        _read_all(tmp_path / "bad.pkl", "tapvid-kubric")


def test_reader_rejects_files_that_are_not_whole_pickles(tmp_path):
    whole = pickle.dumps({"v": _record()})
    cases = {
        "truncated.pkl": whole[: len(whole) // 2],
        "empty.pkl": b"",
        "text.pkl": b"this is not a pickle\n",
        "unknown_class.pkl": b"\x80\x03cno_such_module\nThing\nq\x00.",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(TapVidFormatError, match="cannot unpickle"):
            _read_all(tmp_path / name, "tapvid-davis")
    (tmp_path / "trailing.pkl").write_bytes(whole + b"junk")
    with pytest.raises(TapVidFormatError, match="after the end of the pickle"):
        _read_all(tmp_path / "trailing.pkl", "tapvid-davis")
    with pytest.raises(FileNotFoundError):
        _read_all(tmp_path / "missing.pkl", "tapvid-davis")


def _kinetics(folder: Path, shards: dict[str, object]) -> Path:
    folder.mkdir()
    for name, data in shards.items():
        _dump(folder / name, data)
    return folder


def test_reader_checks_kinetics_records(tmp_path):
    record = _record("tapvid-kinetics")
    small = cv2.imencode(".jpg", _frames()[0, :8, :8])[1].tobytes()
    other_size = record["video"].copy()
    other_size[2] = small
    cases = [
        ({**record, "video_id": None}, "'video_id' must be a str"),
        ({k: v for k, v in record.items() if k != "video_id"}, r"missing keys \['video_id'\]"),
        ({**record, "video": _frames()}, "1-D object array of JPEG bytes"),
        ({**record, "video": np.array([], dtype=object)}, "1-D object array"),
        ({**record, "video": np.array(["a"] * T, dtype=object)}, "frame 0 is str, not bytes"),
        ({**record, "video": np.array([b"\xff\xd8junk"] * T, dtype=object)}, "not a decodable"),
        ({**record, "video": np.array([b""] * T, dtype=object)}, "frame 0 is not a decodable"),
        ({**record, "video": other_size}, "frame 2 is 8x8, frame 0 is 48x32"),
        ({**record, "video": record["video"][:-1]}, r"'points' has shape \(3, 6, 2\)"),
    ]
    for i, (bad, message) in enumerate(cases):
        folder = _kinetics(tmp_path / f"k{i}", {"0000_of_0001.pkl": [record, bad]})
        with pytest.raises(TapVidFormatError, match=message) as error:
            _read_all(folder, "tapvid-kinetics")
        assert "0000_of_0001.pkl: video 1" in str(error.value)
    # a list or tuple of JPEG bytes is accepted as well as an object array
    folder = _kinetics(
        tmp_path / "ok", {"0000_of_0001.pkl": [{**record, "video": tuple(record["video"])}]}
    )
    assert [v[0] for v in read_dataset(folder, "tapvid-kinetics")] == ["yt1"]


def test_reader_checks_the_kinetics_shard_set(tmp_path):
    record = _record("tapvid-kinetics")
    cases = [
        ({"0000_of_0003.pkl": [record], "0002_of_0003.pkl": []}, r"missing \['0001_of_0003.pkl'\]"),
        ({"0000_of_0001.pkl": [], "0001_of_0001.pkl": []}, r"unexpected \['0001_of_0001.pkl'\]"),
        ({"0000_of_0002.pkl": [], "0001_of_0003.pkl": []}, "disagree on the shard count"),
        ({"other.pkl": [record]}, "no shard files"),
        ({"0000_of_0001.pkl": {"yt1": record}}, "top level is a dict, expected a list"),
    ]
    for i, (shards, message) in enumerate(cases):
        with pytest.raises(TapVidFormatError, match=message):
            _read_all(_kinetics(tmp_path / f"k{i}", shards), "tapvid-kinetics")
    _dump(tmp_path / "file.pkl", [record])
    with pytest.raises(TapVidFormatError, match="folder of shards"):
        _read_all(tmp_path / "file.pkl", "tapvid-kinetics")
