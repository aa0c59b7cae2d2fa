"""The restricted unpickler and the opcode scan: every pickle the writers produce (and the
formats under every protocol) loads exactly as ``pickle.load`` would, and no pickle that
names anything else runs it, under any protocol or spelling."""

import io
import os
import pickle
import pickletools
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy._core import multiarray

from model.tapvid.errors import TapVidFormatError
from model.tapvid.formats import read_dataset
from model.tapvid.safe_pickle import ForbiddenGlobal, load, scan_globals
from model.tapvid.writers import WRITERS

PROTOCOLS = range(pickle.HIGHEST_PROTOCOL + 1)


def _dataset() -> dict[str, Any]:
    """Every kind of value the three formats hold (arrays of each dtype, JPEG object arrays,
    str, bytes, numbers, None, nested containers; a shared array as the memo makes it)."""
    frames = np.arange(2 * 4 * 5 * 3, dtype=np.uint8).reshape(2, 4, 5, 3)
    record = {
        "video": frames,
        "points": np.linspace(0, 1, 2 * 2 * 2, dtype=np.float32).reshape(2, 2, 2),
        "occluded": np.array([[True, False], [False, False]]),
    }
    kinetics = {
        "video": np.array([b"\xff\xd8jpeg" * 300, b"\x00\n" * 2000], dtype=object),
        "points": np.zeros((0, 2, 2), np.float64),
        "occluded": np.zeros((0, 2), bool),
        "video_id": "yt-é",
    }
    extra = [1, -(2**70), 2.5, None, True, ("a", b"b"), np.float32(1.5), np.int64(7), frames]
    return {"bear": record, "kinetics": [kinetics], "extra": extra}


def _same(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert (a == b).all() if a.dtype != object else list(a) == list(b)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            _same(a[key], b[key])
    elif isinstance(a, list | tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    else:
        assert a == b


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_every_protocol_loads_what_pickle_loads(protocol: int) -> None:
    data = pickle.dumps(_dataset(), protocol=protocol)
    scan_globals(io.BytesIO(data))
    _same(load(io.BytesIO(data)), pickle.loads(data))


@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_the_writers_pickles_pass_the_scan_and_read_back(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("k" if fmt == "tapvid-kinetics" else "out.pkl")
    frames = np.random.default_rng(0).integers(0, 255, (3, 16, 24, 3), dtype=np.uint8)
    points = np.full((2, 3, 2), 8.0)
    kwargs = {"n_shards": 2} if fmt == "tapvid-kinetics" else {}
    with WRITERS[fmt](path, **kwargs) as writer:
        for name in ("a", "b", "c"):
            writer.add(name, frames, points, np.zeros((2, 3), bool), 24, 16, resolution="native")
    for file in sorted(path.iterdir()) if path.is_dir() else [path]:
        with file.open("rb") as f:
            scan_globals(f)
    assert [name for name, *_ in read_dataset(path, fmt)] == (
        ["a", "c", "b"] if fmt == "tapvid-kinetics" else ["a", "b", "c"]
    )


class _Reduce:
    """Pickles as a call of ``function(*args)``."""

    def __init__(self, function: Any, *args: Any) -> None:
        self.function, self.args = function, args

    def __reduce__(self) -> tuple[Any, ...]:
        return (self.function, self.args)


def _payloads(marker: Path) -> list[tuple[str, Any]]:
    command = f"touch {marker}"
    return [
        ("posix.system", _Reduce(os.system, command)),
        ("builtins.exec", _Reduce(exec, f"open({str(marker)!r}, 'w')")),
        ("builtins.open", _Reduce(open, str(marker), "w")),
        ("subprocess.Popen", _Reduce(subprocess.Popen, ["touch", str(marker)])),
        ("builtins.getattr", _Reduce(getattr, "text", "upper")),
        ("numpy.load", _Reduce(np.load, str(marker))),
    ]


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_payloads_are_refused_by_name_and_never_run(tmp_path: Path, protocol: int) -> None:
    marker = tmp_path / "ran"
    for name, payload in _payloads(marker):
        data = pickle.dumps({"v": {"video": [payload]}}, protocol=protocol)
        named = rf"\.{name.split('.')[1]}, "  # protocols 0-2 say __builtin__ for builtins
        with pytest.raises(ForbiddenGlobal, match=named):
            scan_globals(io.BytesIO(data))
        with pytest.raises(ForbiddenGlobal, match=named):
            load(io.BytesIO(data))
        assert not marker.exists()


def test_hand_made_globals_are_refused_however_they_are_spelt(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    command = f"touch {marker}".encode()
    stack_global_from_memo = (  # the names pushed, memoised, and fetched back by BINGET
        b"\x80\x04\x8c\x05posix\x940\x8c\x06system\x940h\x00h\x01\x93"
        + b"\x8c" + bytes([len(command)]) + command + b"\x85R."
    )  # fmt: skip
    inst = b"(S'" + command + b"'\nios\nsystem\n."
    numpy_aliased = b"cnumpy\nsys\n."  # a module attribute of numpy is not an allowed name
    for data, name in [
        (stack_global_from_memo, "posix.system"),
        (inst, "os.system"),
        (numpy_aliased, "numpy.sys"),
    ]:
        pickletools.dis(io.BytesIO(data), out=io.StringIO())  # the test pickles are well formed
        with pytest.raises(ForbiddenGlobal, match=name.replace(".", r"\.")):
            scan_globals(io.BytesIO(data))
        with pytest.raises(ForbiddenGlobal, match=name.replace(".", r"\.")):
            load(io.BytesIO(data))
    assert not marker.exists()


class _ArrayState:
    """Pickles as numpy does an array: ``_reconstruct(*args)`` then ``BUILD`` with ``state``."""

    def __init__(self, state: tuple[Any, ...], shape: tuple[int, ...] = (0,)) -> None:
        self.state, self.shape = state, shape

    def __reduce__(self) -> tuple[Any, ...]:
        return (multiarray._reconstruct, (np.ndarray, self.shape, b"b"), self.state)


def test_the_allowed_builders_refuse_arguments_that_would_harm() -> None:
    def state(shape: tuple[int, ...], dtype: str, data: Any) -> bytes:
        return pickle.dumps(_ArrayState((1, shape, np.dtype(dtype), False, data)), protocol=2)

    for data, message in [
        (b"c_codecs\nencode\n(Vabc\nVrot13\ntR.", "rot13"),
        (b"c__builtin__\nbytes\n(J\x00\x00\x00\x40tR.", "bytes"),  # bytes(2**30)
        (state((1000,), "O", [b"a"]), "object array"),  # numpy would read past the list: crash
        (state((2,), "O", [b"a", [b"nested"]]), "only bytes"),
        (state((2,), "u1", b"abc"), "buffer size does not match"),  # numpy's own check
    ]:
        with pytest.raises(ValueError, match=message):
            load(io.BytesIO(data))
    # The shape handed to _reconstruct would be allocated by numpy; here it is ignored.
    huge = _ArrayState((1, (3,), np.dtype("u1"), False, b"abc"), shape=(2**40,))
    assert load(io.BytesIO(pickle.dumps(huge, protocol=2))).tolist() == [97, 98, 99]


def test_the_scan_reads_big_arguments_by_seeking_and_names_broken_files() -> None:
    big = pickle.dumps({"video": np.zeros((64, 256, 256, 3), np.uint8)}, protocol=4)

    class Counting(io.BytesIO):
        most = 0

        def read(self, size: int | None = -1) -> bytes:
            out = super().read(size)
            Counting.most = max(Counting.most, len(out))
            return out

    scan_globals(Counting(big))
    assert Counting.most < 4096  # 12 MiB of frames were skipped, not read
    for broken in (big[: len(big) // 2], b"", b"\xfe\xfe", b"c" + b"x" * 5000):
        with pytest.raises(TapVidFormatError, match="not a"):
            scan_globals(io.BytesIO(broken))
