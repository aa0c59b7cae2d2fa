"""Loading TAP-Vid pickles without running code from them.

``pickle.load`` calls whatever the file names (``os.system`` through ``__reduce__`` is one
opcode away), so a dataset from a stranger would be a shell on the machine. TAP-Vid pickles
only ever hold dicts, lists, tuples, str, bytes, numbers, bools, ``None`` and numpy arrays
(object arrays of JPEG bytes for kinetics), so the only callables they may name are numpy's
own reconstructors in :data:`ALLOWED`. Anything else is refused before it is looked up:

- :func:`load` unpickles with :class:`RestrictedUnpickler`, whose ``find_class`` knows only
  those names (the security barrier: nothing else is ever imported or called);
- :func:`scan_globals` reads a pickle's opcodes without building anything (large byte
  strings are skipped by seeking) and names the first global outside the list, so that an
  upload can be refused with a 4xx before it is stored.

Both raise :class:`ForbiddenGlobal` (a ``TapVidFormatError``) naming the refused
``module.name``.
"""

from __future__ import annotations

import _codecs
import io
import math
import pickle
import pickletools
from typing import IO, Any

import numpy as np
from numpy._core import multiarray, numeric

from model.tapvid.errors import TapVidFormatError


def _latin1_encode(text: str, encoding: str = "utf-8") -> bytes:
    """``_codecs.encode`` as protocols 0-2 use it to rebuild bytes: latin-1 only."""
    if encoding not in ("latin1", "latin-1"):
        raise TapVidFormatError(f"_codecs.encode with encoding {encoding!r} is not allowed")
    return _codecs.encode(text, encoding)


def _empty_bytes(*args: Any) -> bytes:
    """``bytes()`` as protocols 0-2 write an empty bytes object (``bytes(n)`` would allocate
    ``n`` bytes, so no argument is allowed)."""
    if args:
        raise TapVidFormatError("bytes(...) with arguments is not allowed")
    return b""


class _ArrayBuilder:
    """What numpy's ``_reconstruct`` makes before ``BUILD`` gives it the array's state.

    numpy would allocate the shape it is given there (any size) and, for object arrays,
    reads past the end of a state list shorter than the shape (a crash); so the state is
    checked first, and :func:`_resolve` swaps each builder for its array after loading."""

    array: np.ndarray | None = None

    def __setstate__(self, state: Any) -> None:
        if not isinstance(state, tuple) or len(state) not in (4, 5):
            raise TapVidFormatError("an array's pickled state is malformed")
        shape, dtype, data = state[-4], state[-3], state[-1]
        if not isinstance(dtype, np.dtype) or not isinstance(shape, tuple):
            raise TapVidFormatError("an array's pickled state is malformed")
        if dtype.hasobject:
            n = math.prod(shape) if all(isinstance(d, int) and d >= 0 for d in shape) else -1
            if dtype != np.dtype(object) or not isinstance(data, list) or len(data) != n:
                raise TapVidFormatError("an object array's pickled state is malformed")
            if not all(isinstance(item, bytes | str | int | float | None) for item in data):
                raise TapVidFormatError("an object array may hold only bytes, str and numbers")
        array = multiarray._reconstruct(np.ndarray, (0,), b"b")
        array.__setstate__(state)
        self.array = array


def _reconstruct(subtype: Any, _shape: Any, _dtype: Any) -> _ArrayBuilder:
    if subtype is not np.ndarray:
        raise TapVidFormatError("only plain numpy arrays are allowed")
    return _ArrayBuilder()


ALLOWED: dict[tuple[str, str], Any] = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): _latin1_encode,
    ("__builtin__", "bytes"): _empty_bytes,
    ("builtins", "bytes"): _empty_bytes,
    **{
        (module, name): value
        for package in ("numpy._core", "numpy.core")  # numpy 2 and the numpy 1 spelling
        for module, name, value in (
            (f"{package}.multiarray", "_reconstruct", _reconstruct),
            (f"{package}.multiarray", "scalar", multiarray.scalar),
            (f"{package}.numeric", "_frombuffer", numeric._frombuffer),
        )
    },
}
"""``(module, name)`` -> what a TAP-Vid pickle may name (numpy arrays, dtypes and scalars
under every protocol; bytes under protocols 0-2), each checked before it builds anything."""


class ForbiddenGlobal(TapVidFormatError):
    """The pickle names a class or function that a TAP-Vid dataset never contains."""

    def __init__(self, module: str, name: str) -> None:
        super().__init__(
            f"the pickle names {module}.{name}, which a TAP-Vid dataset never contains "
            "(only dicts, lists, str, bytes, numbers and numpy arrays are allowed); refused "
            "without loading it"
        )


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that can build TAP-Vid data and nothing else (module docstring)."""

    def find_class(self, module: str, name: str) -> Any:
        try:
            return ALLOWED[module, name]
        except KeyError:
            raise ForbiddenGlobal(module, name) from None

    def persistent_load(self, pid: Any) -> Any:
        raise TapVidFormatError("the pickle uses persistent ids, which TAP-Vid never does")


def load(file: IO[bytes]) -> Any:
    """Unpickle one object from ``file`` with :class:`RestrictedUnpickler`."""
    loaded = RestrictedUnpickler(file).load()
    try:
        return _resolve(loaded, {})
    except RecursionError:
        raise TapVidFormatError("the pickle nests containers too deeply") from None


def _resolve(value: Any, done: dict[int, Any]) -> Any:
    """``value`` with every :class:`_ArrayBuilder` inside dicts, lists and tuples replaced by
    its array (lists and dicts in place; shared and cyclic containers stay so)."""
    if isinstance(value, _ArrayBuilder):
        if value.array is None:
            raise TapVidFormatError("an array in the pickle never received its data")
        return value.array
    if not isinstance(value, dict | list | tuple) or id(value) in done:
        return done.get(id(value), value)
    done[id(value)] = value
    if isinstance(value, list):
        value[:] = [_resolve(item, done) for item in value]
    elif isinstance(value, dict):
        for key in list(value):
            value[key] = _resolve(value[key], done)
    else:
        done[id(value)] = value = tuple(_resolve(item, done) for item in value)
    return value


_STRINGS = {"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE", "STRING",
            "BINSTRING", "SHORT_BINSTRING"}  # fmt: skip
_PUTS = {"PUT", "BINPUT", "LONG_BINPUT"}
_GETS = {"GET", "BINGET", "LONG_BINGET"}
_LENGTH_PREFIX = {
    pickletools.TAKEN_FROM_ARGUMENT1: 1,
    pickletools.TAKEN_FROM_ARGUMENT4: 4,
    pickletools.TAKEN_FROM_ARGUMENT4U: 4,
    pickletools.TAKEN_FROM_ARGUMENT8U: 8,
}
_MAX_NAME = 1024  # longer strings cannot be module or attribute names; they are skipped
_CODES = {op.code.encode("latin-1"): op for op in pickletools.opcodes}
_MARK = object()


def scan_globals(file: IO[bytes]) -> None:
    """Walk the opcodes of one pickle in ``file`` (seekable), building nothing, and raise
    :class:`ForbiddenGlobal` at the first global (``GLOBAL``, ``STACK_GLOBAL``, ``INST``,
    extension code) that :data:`ALLOWED` lacks; ``TapVidFormatError`` when the stream is not
    a whole pickle.

    A stack of just the string values is kept (everything else is a placeholder), as far as
    needed to know the two names a ``STACK_GLOBAL`` takes."""
    stack: list[Any] = []
    memo: dict[int, Any] = {}
    while True:
        code = file.read(1)
        op = _CODES.get(code)
        if op is None:
            raise TapVidFormatError(
                "not a whole pickle: the file ends early"
                if not code
                else f"not a pickle: unknown opcode {code!r} at byte {file.tell() - 1}"
            )
        value = _argument(file, op)
        if op.name == "STOP":
            return
        if op.name in ("GLOBAL", "INST"):
            module, name = value.split(" ", 1) if value else ("?", "?")
            if (module, name) not in ALLOWED:
                raise ForbiddenGlobal(module, name)
        elif op.name.startswith("EXT"):
            raise ForbiddenGlobal("copyreg", f"extension code {value}")
        elif op.name == "STACK_GLOBAL":
            name, module = stack.pop() if stack else None, stack.pop() if stack else None
            if not (isinstance(module, str) and isinstance(name, str)):
                raise ForbiddenGlobal(str(module), f"{name} (names not read from the file itself)")
            if (module, name) not in ALLOWED:
                raise ForbiddenGlobal(module, name)
            stack.append(None)
            continue
        if op.name in _PUTS or op.name == "MEMOIZE":
            memo[len(memo) if op.name == "MEMOIZE" else value] = stack[-1] if stack else None
            continue
        if op.name in _GETS:
            stack.append(memo.get(value))
            continue
        below = op.stack_before
        if pickletools.markobject in below:  # the items down to the mark, and those under it
            while stack and stack.pop() is not _MARK:
                pass
            below = below[: below.index(pickletools.markobject)]
        del stack[max(len(stack) - len(below), 0) :]
        for pushed in op.stack_after:
            stack.append(_MARK if pushed is pickletools.markobject else
                         value if op.name in _STRINGS else None)  # fmt: skip


def _argument(file: Any, op: pickletools.OpcodeInfo) -> Any:
    """Read ``op``'s argument: its value when it is small, ``None`` when it was skipped."""
    arg = op.arg
    if arg is None:
        return None
    if arg.n in _LENGTH_PREFIX:
        size_bytes = _LENGTH_PREFIX[arg.n]
        prefix = file.read(size_bytes)
        if len(prefix) < size_bytes:
            raise TapVidFormatError("not a whole pickle: the file ends early")
        size = int.from_bytes(prefix, "little", signed=arg.n == pickletools.TAKEN_FROM_ARGUMENT4)
        if size < 0:
            raise TapVidFormatError(f"not a pickle: negative length at byte {file.tell()}")
        if size > _MAX_NAME or op.name not in _STRINGS:
            file.seek(size, io.SEEK_CUR)
            return None
        data = prefix + file.read(size)
        if len(data) < size_bytes + size:
            raise TapVidFormatError("not a whole pickle: the file ends early")
        return arg.reader(io.BytesIO(data))
    if arg.n == pickletools.UP_TO_NEWLINE:  # protocol 0 puts whole arrays on one line
        lines = [_skip_line(file) for _ in range(2 if arg.name.endswith("_pair") else 1)]
        if None in lines:
            return None
        file = io.BytesIO(b"".join(lines))  # type: ignore[arg-type]
    try:
        return arg.reader(file)
    except ValueError as error:
        raise TapVidFormatError(f"not a pickle: {error}") from error


def _skip_line(file: IO[bytes]) -> bytes | None:
    """The rest of the line (with its newline) when it is short, else ``None`` once it has
    been read past in pieces (so a long line never sits in memory)."""
    line = file.readline(_MAX_NAME + 1)
    if line.endswith(b"\n"):
        return line
    while line:
        line = file.readline(1 << 16)
        if line.endswith(b"\n"):
            return None
    raise TapVidFormatError("not a whole pickle: the file ends early")
