"""Compact, chunked storage of a video's forward and backward optical flow.

A 250-frame 1080p video has 249 frame pairs; as float32 its flow is 4.1 GB per direction. The
track assist needs all of it but reads it in pieces (a few frames, a window around a point),
so it is stored here as a zarr v3 group with two arrays, ``forward`` and ``backward``, each of
logical shape ``[n_pairs, H, W, 2]`` (``flow[i, row, col] = (dx, dy)``, DESIGN.md). A store
may also hold flow between frames ``k`` apart (``forward_4``, ``backward_4``, ...: *skips*,
which let a chained point step over an occluder, ``opticalflow.chains``), stored the same way.

Layout: each frame pair of a direction is one stored object, a zarr *shard*, made of
``block x block``-pixel inner chunks (:data:`DEFAULT_BLOCK`, 64) and ending in zarr's index
of where each block lies. A reader fetches the index and the byte range of the blocks a key
touches, and decodes only those: a point's 2x2 window decodes 8 K values, not a 256 x 256
tile's 131 K. One object per pair keeps the file count low and suits range reads from an
object store. :class:`FlowArray` reads and :meth:`FlowStore.write` writes these objects
directly through the zarr store (zarr's own per-call machinery cost 2.7 ms a read and 110 ms a
pair written); what they read and write is plain zarr v3 sharding, which zarr itself reads
too. Stores written before (chunks of one pair by ``256 x 256`` pixels, no shards) are read
the same way, a whole chunk being one block; any other layout is read through zarr.

Encoding (lossy only in the first step, and within a proven bound):

1. **Fixed point**: ``round(flow * SCALE)`` as int16 with ``SCALE = 24`` units per pixel.
   Rounding moves each component by at most ``1/48`` px, so every flow *vector* moves by at
   most ``sqrt(2) / 48 = 0.0295 < 1/32`` px. Components beyond ``MAX_FLOW = 32767 / 24 =
   1365.29`` px (in either direction) are clipped to it; :meth:`FlowStore.write` returns how
   many were. NaN is stored as ``MISSING`` (-32768), which is also the fill value: a block
   never written reads back as NaN, never as a plausible zero flow. Skips are stored at
   :data:`SKIP_SCALE` = 4 units per pixel (each array's ``scale`` attribute says which).
2. **Lossless**: components are split into planes (transpose) and each plane of a block is
   replaced by its 2-D planar prediction residual ``x[r, c] - x[r, c-1] - x[r-1, c] +
   x[r-1, c-1]`` (:class:`Delta2D`; smooth flow leaves small residuals), then bit-shuffled
   and zstd-compressed by blosc. DIS flow of 1080p synthetic video takes 1.05-1.38 MB per
   frame pair for both directions in 256-px chunks (0.26-0.34 GB for a 250-frame video; the
   noisier end is sensor noise plus JPEG), against 16.6 MB as int16 and 33 MB as float32; see
   ``benchmarks/flow_speed.py``. 64-px blocks take 8-9% more (on vtest.avi's 576p DIS flow
   and on synthetic 1080p): each block's first row and column are predicted from nothing.

A store is created with ``complete = false`` in its attributes; :meth:`FlowStore.mark_complete`
sets it once every pair of both directions has been written, so a store left half-written by
a crash is recognised (:meth:`FlowStore.open` refuses it unless asked not to).
"""

from __future__ import annotations

import asyncio
import math
import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import google_crc32c  # zarr's own crc32c codec uses it, for the same shard index checksum
import numpy as np
import zarr
from numcodecs import Blosc
from zarr.abc.codec import ArrayArrayCodec, Codec
from zarr.abc.store import (
    ByteRequest,
    RangeByteRequest,
    Store,
    SuffixByteRequest,
    SupportsGetSync,
    SupportsSetSync,
)
from zarr.codecs import (
    BloscCodec,
    BloscShuffle,
    BytesCodec,
    Crc32cCodec,
    ShardingCodec,
    ShardingCodecIndexLocation,
    TransposeCodec,
)
from zarr.codecs.bytes import Endian
from zarr.core.array_spec import ArraySpec
from zarr.core.buffer import NDBuffer, default_buffer_prototype
from zarr.core.sync import sync
from zarr.registry import register_codec
from zarr.storage import StorePath

from opticalflow.engines import Direction

DIRECTIONS: tuple[Direction, ...] = ("forward", "backward")

SCALE = 24  # int16 units per pixel
MAX_FLOW = 32767 / SCALE  # largest storable component, px
MISSING = -32768  # int16 code for "no value" (NaN)
MAX_ERROR = np.sqrt(2) / (2 * SCALE)  # bound on the quantisation error of a flow vector, px
SKIP_SCALE = 4
"""int16 units per pixel of the skips: each component within 1/8 px, far inside the error of
flow between frames 16 apart (pixels), and half the bytes that :data:`SCALE` takes."""
SKIP_MAX_ERROR = np.sqrt(2) / (2 * SKIP_SCALE)  # bound on a skip vector's quantisation error
DEFAULT_BLOCK = 64
"""Side of the square blocks (inner chunks) that a read decodes, px. Decoding one takes about
70 us against 0.85 ms for a 256-px one; 32 px halves that again but stores 45% more."""
DEFAULT_TILE_CACHE_BYTES = 256 * 2**20
MAX_INDEXES = 2048
"""Shard indexes one reader keeps, so that a pair read again costs one read, not two; past
that many it starts over, so a reader holds at most 16 MB of them at 1080p (8 KB each)."""
FORMAT = "tapvid-annotator/flow"
VERSION = 1
_NOT_STORED = 2**64 - 1  # a shard index's offset and length of a block that was never stored
_SHUFFLES = {
    BloscShuffle.noshuffle: Blosc.NOSHUFFLE,
    BloscShuffle.shuffle: Blosc.SHUFFLE,
    BloscShuffle.bitshuffle: Blosc.BITSHUFFLE,
}


class IncompleteFlowStoreError(RuntimeError):
    """The store was never marked complete: its writer stopped before the last pair."""


@dataclass(frozen=True)
class Delta2D(ArrayArrayCodec):
    """Lossless 2-D planar prediction over the last two axes of an integer chunk.

    Encodes ``x`` as ``diff(diff(x, axis=-1), axis=-2)`` with zeros before the first row and
    column, in wrapping integer arithmetic; decodes with the two cumulative sums.
    """

    is_fixed_size = True
    name = "tapvid_annotator.delta2d"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        return cls()

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name}

    def resolve_metadata(self, chunk_spec: ArraySpec) -> ArraySpec:
        return chunk_spec

    @staticmethod
    def encode_array(x: np.ndarray) -> np.ndarray:
        r = np.diff(x, axis=-1, prepend=np.zeros_like(x[..., :1]))
        return np.diff(r, axis=-2, prepend=np.zeros_like(r[..., :1, :]))

    @staticmethod
    def decode_array(r: np.ndarray) -> np.ndarray:
        x = np.add.accumulate(r, axis=-2, dtype=r.dtype)
        return np.add.accumulate(x, axis=-1, dtype=r.dtype, out=x)

    async def _encode_single(self, chunk: NDBuffer, chunk_spec: ArraySpec) -> NDBuffer:
        out = await asyncio.to_thread(self.encode_array, np.asarray(chunk.as_ndarray_like()))
        return chunk_spec.prototype.nd_buffer.from_ndarray_like(out)

    async def _decode_single(self, chunk: NDBuffer, chunk_spec: ArraySpec) -> NDBuffer:
        out = await asyncio.to_thread(self.decode_array, np.asarray(chunk.as_ndarray_like()))
        return chunk_spec.prototype.nd_buffer.from_ndarray_like(out)

    def compute_encoded_size(self, input_byte_length: int, _chunk_spec: ArraySpec) -> int:
        return input_byte_length


register_codec(Delta2D.name, Delta2D)


def quantize(flow: np.ndarray, scale: int = SCALE) -> tuple[np.ndarray, int]:
    """Flow (float, any shape) -> int16 fixed point of ``scale`` units per pixel, and the
    number of clipped components."""
    scaled = np.multiply(flow, scale, dtype=np.float32)
    missing = np.isnan(scaled)
    clipped = int(np.count_nonzero(np.abs(scaled) > 32767))
    np.rint(scaled, out=scaled)
    np.clip(scaled, -32767, 32767, out=scaled)
    if missing.any():
        scaled[missing] = 0
    codes = scaled.astype(np.int16)
    codes[missing] = MISSING
    return codes, clipped


def dequantize(codes: np.ndarray, scale: int = SCALE) -> np.ndarray:
    """int16 fixed point of ``scale`` units per pixel -> float32 pixels, NaN where
    ``MISSING``."""
    flow = codes.astype(np.float32)
    flow /= scale
    flow[codes == MISSING] = np.nan
    return flow


class TileCache:
    """Decoded blocks (one frame pair by one block, int16 codes) and shard indexes of every
    open store in the process, least recently used dropped beyond ``max_bytes``. Thread-safe.

    A save reads the same blocks again and again (the frames around the keyframes it changed,
    the propagation after the last one), so keeping them decoded spares the reads and the
    decoding of the next save."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._tiles: OrderedDict[Hashable, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> np.ndarray | None:
        with self._lock:
            tile = self._tiles.get(key)
            if tile is not None:
                self._tiles.move_to_end(key)
            return tile

    def put(self, key: Hashable, tile: np.ndarray) -> None:
        if tile.nbytes > self.max_bytes:
            return
        with self._lock:
            old = self._tiles.pop(key, None)
            self._bytes += tile.nbytes - (old.nbytes if old is not None else 0)
            self._tiles[key] = tile
            while self._bytes > self.max_bytes:
                _, dropped = self._tiles.popitem(last=False)
                self._bytes -= dropped.nbytes

    @property
    def nbytes(self) -> int:
        return self._bytes

    def clear(self) -> None:
        with self._lock:
            self._tiles.clear()
            self._bytes = 0


TILES = TileCache(DEFAULT_TILE_CACHE_BYTES)
"""The process's tile cache (``TILES.max_bytes`` may be changed; 0 turns it off)."""

Block = tuple[int, int]
"""``(row, col)`` of a block in a frame pair's grid of blocks."""
Location = str | Path | Store | StorePath
"""Where a store is: a local folder, or a zarr store (``zarr.storage.ObjectStore`` for S3 and
the like: a block is then a range request) or a place in one."""


class FlowArray:
    """One direction's flow, read as float32 ``[n_pairs, H, W, 2]`` in pixels.

    Indexing is numpy basic indexing on that shape: ``a[i]`` is pair ``i`` ``[H, W, 2]``,
    ``a[i, r0:r1, c0:c1]`` a window, ``a[i0:i1]`` several pairs. Only the blocks that the key
    touches are read and decoded (see the module docstring), and decoded blocks are kept in
    :data:`TILES` under ``name`` (which must change when the store is written anew; ``None``
    keeps nothing).
    """

    def __init__(self, array: zarr.Array, name: Hashable = None) -> None:
        self._array = array
        self._name = name
        self.scale = int(array.attrs.get("scale", SCALE))  # int16 units per pixel
        self._shape: tuple[int, int, int, int] = tuple(array.shape)  # type: ignore[assignment]
        self._layout = _Layout.of(array)
        self._indexes: dict[str, np.ndarray | None] = {}  # shard indexes read by this reader

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return self._shape  # the array's, read once: a read of a point asks for it often

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        layout = self._layout
        one = self._in_one_block(key) if layout is not None else None
        if one is not None:  # a point's window: most reads, so without the general path
            i, (br, bc), rows, cols = one
            return dequantize(self._blocks(i, [(br, bc)])[0][rows, cols], self.scale)
        window = _window(key, self.shape) if layout is not None else None
        if layout is None or window is None:
            return dequantize(np.asarray(self._array[key]), self.scale)
        pairs, (r0, r1), (c0, c1), squeeze = window
        bh, bw = layout.block
        wanted = [
            (br, bc)
            for br in range(r0 // bh, (r1 - 1) // bh + 1)
            for bc in range(c0 // bw, (c1 - 1) // bw + 1)
        ]
        out = np.empty((len(pairs), r1 - r0, c1 - c0, 2), np.int16)
        for k, i in enumerate(pairs):
            for (br, bc), block in zip(wanted, self._blocks(i, wanted), strict=True):
                y0, x0 = max(r0, br * bh), max(c0, bc * bw)
                y1, x1 = min(r1, (br + 1) * bh), min(c1, (bc + 1) * bw)
                out[k, y0 - r0 : y1 - r0, x0 - c0 : x1 - c0] = block[
                    y0 - br * bh : y1 - br * bh, x0 - bc * bw : x1 - bc * bw
                ]
        return dequantize(out[0] if squeeze else out, self.scale)

    def _in_one_block(self, key: Any) -> tuple[int, Block, slice, slice] | None:
        """For ``[i, r0:r1, c0:c1]`` (unit steps, inside the image) within one block: pair
        ``i``, the block, and the rows and columns within it; else None."""
        if type(key) is not tuple or len(key) != 3:
            return None
        i, rows, cols = key
        if type(rows) is not slice or type(cols) is not slice or not isinstance(i, int):
            return None
        n, height, width = self._shape[:3]
        r0, r1, c0, c1 = rows.start, rows.stop, cols.start, cols.stop
        if rows.step is not None or cols.step is not None or None in (r0, r1, c0, c1):
            return None
        if not (0 <= i < n and 0 <= r0 < r1 <= height and 0 <= c0 < c1 <= width):
            return None
        assert self._layout is not None
        bh, bw = self._layout.block
        br, bc = r0 // bh, c0 // bw
        if (r1 - 1) // bh != br or (c1 - 1) // bw != bc:
            return None
        return i, (br, bc), slice(r0 - br * bh, r1 - br * bh), slice(c0 - bc * bw, c1 - bc * bw)

    def _write(self, i: int, codes: np.ndarray) -> None:
        """Store pair ``i`` (int16 codes ``[H, W, 2]``)."""
        if self._layout is not None and self._layout.per_shard is not None:
            self._layout.write(i, codes)
        else:  # a layout this module does not write itself
            self._array[i] = codes
        self._indexes.clear()

    def _blocks(self, i: int, wanted: list[Block]) -> list[np.ndarray]:
        """The int16 codes ``[bh, bw, 2]`` of blocks ``wanted`` of pair ``i``, from
        :data:`TILES` where they are kept, the others read (and kept)."""
        assert self._layout is not None
        if self._name is None or TILES.max_bytes <= 0:
            return self._layout.read(i, wanted, self._index)
        keys = [(self._name, i, *b) for b in wanted]
        found = [TILES.get(key) for key in keys]
        missing = [b for b, block in zip(wanted, found, strict=True) if block is None]
        if missing:
            read = dict(zip(missing, self._layout.read(i, missing, self._index), strict=True))
            for k, b in enumerate(wanted):
                if found[k] is None:
                    block = found[k] = read[b]
                    block.flags.writeable = False  # shared by every reader
                    TILES.put(keys[k], block)
        return found  # type: ignore[return-value]

    def _index(self, key: str) -> np.ndarray | None:
        """The index of shard ``key`` (see :meth:`_Layout.index`): read once by this reader,
        and kept in :data:`TILES` for the next (a save that meets a block it has not decoded
        yet then costs one read, not two)."""
        if key in self._indexes:
            return self._indexes[key]
        kept = self._name is not None and TILES.max_bytes > 0
        index = TILES.get((self._name, key)) if kept else None
        if index is None:
            assert self._layout is not None
            index = self._layout.index(key)
            if kept and index is not None:
                TILES.put((self._name, key), index)
        if len(self._indexes) >= MAX_INDEXES:
            self._indexes.clear()
        self._indexes[key] = index
        return index


def _window(key: Any, shape: tuple[int, ...]) -> tuple[range, tuple, tuple, bool] | None:
    """``(pairs, (r0, r1), (c0, c1), one pair)`` for the keys :class:`FlowArray` serves from
    blocks (``i``, ``i0:i1``, with optional unit-step row and column slices), else None."""
    parts = key if isinstance(key, tuple) else (key,)
    if len(parts) > 3 or not parts:
        return None
    n, height, width = shape[:3]
    first = parts[0]
    if isinstance(first, int | np.integer):
        i = int(first) + (n if first < 0 else 0)
        if not 0 <= i < n:
            raise IndexError(f"pair {first} is outside 0..{n - 1}")
        pairs, squeeze = range(i, i + 1), True
    elif isinstance(first, slice) and first.step in (None, 1):
        pairs, squeeze = range(*first.indices(n)), False
    else:
        return None
    spans = []
    for part, size in zip((*parts[1:], slice(None), slice(None))[:2], (height, width), strict=True):
        if not isinstance(part, slice) or part.step not in (None, 1):
            return None
        start, stop, _ = part.indices(size)
        if stop <= start:
            return None
        spans.append((start, stop))
    if not pairs:
        return None
    return pairs, spans[0], spans[1], squeeze


def _planar_blosc(codecs: Iterable[Codec]) -> BloscCodec | None:
    """The blosc codec of ``codecs`` if they are this module's chain (transpose to planes,
    :class:`Delta2D`, little-endian bytes, blosc), else None."""
    chain = tuple(codecs)
    if len(chain) != 4:
        return None
    transpose, delta, serializer, blosc = chain
    if not (
        isinstance(transpose, TransposeCodec)
        and tuple(transpose.order) == (0, 3, 1, 2)
        and isinstance(delta, Delta2D)
        and isinstance(serializer, BytesCodec)
        and serializer.endian == Endian.little
        and isinstance(blosc, BloscCodec)
    ):
        return None
    return blosc


@dataclass(frozen=True)
class _Layout:
    """Where the blocks of one direction's array lie in its zarr store, and how to decode and
    encode them without zarr's codec pipeline: ``block`` ``(bh, bw)`` pixels, ``per_shard``
    ``(rows, cols)`` of blocks in each shard, or None when every block is a chunk object of
    its own (the layout before shards)."""

    store: Store
    path: str
    metadata: Any  # zarr's ArrayV3Metadata, for its chunk keys
    block: tuple[int, int]
    per_shard: tuple[int, int] | None
    blosc: Blosc
    sync_io: bool  # the store reads and writes without an event loop (a local folder, memory)

    @classmethod
    def of(cls, array: zarr.Array) -> _Layout | None:
        """The layout of ``array`` if it is one this module reads directly, else None."""
        metadata = array.metadata
        if metadata.zarr_format != 3 or array.dtype != np.int16:
            return None
        grid = tuple(getattr(metadata.chunk_grid, "chunk_shape", ()))
        codecs = tuple(metadata.codecs)
        per_shard = None
        if len(codecs) == 1 and isinstance(codecs[0], ShardingCodec):
            sharding = codecs[0]
            index = tuple(sharding.index_codecs)
            if not (
                sharding.index_location == ShardingCodecIndexLocation.end
                and len(index) == 2
                and isinstance(index[0], BytesCodec)
                and index[0].endian == Endian.little
                and isinstance(index[1], Crc32cCodec)
                and len(grid) == 4
            ):
                return None
            shard, grid = grid, tuple(sharding.chunk_shape)
            codecs = tuple(sharding.codecs)
            per_shard = (shard[1] // grid[1], shard[2] // grid[2])
        blosc = _planar_blosc(codecs)
        if blosc is None or len(grid) != 4 or grid[0] != 1 or grid[3] != 2:
            return None
        store = array.store_path.store
        return cls(
            store=store,
            path=array.store_path.path,
            metadata=metadata,
            block=(grid[1], grid[2]),
            per_shard=per_shard,
            blosc=Blosc(
                cname=blosc.cname.value,
                clevel=blosc.clevel,
                shuffle=_SHUFFLES[blosc.shuffle],
                blocksize=blosc.blocksize,
                typesize=2,
            ),
            sync_io=isinstance(store, SupportsGetSync) and isinstance(store, SupportsSetSync),
        )

    def _key(self, coords: tuple[int, ...]) -> str:
        key = self.metadata.encode_chunk_key(coords)
        return f"{self.path}/{key}" if self.path else key

    def _get(self, key: str, byte_range: ByteRequest | None = None) -> np.ndarray | None:
        store: Any = self.store
        if self.sync_io:
            found = store.get_sync(key, prototype=_PROTOTYPE, byte_range=byte_range)
        else:
            found = sync(store.get(key, _PROTOTYPE, byte_range))
        return None if found is None else found.as_numpy_array()

    def _decode(self, data: np.ndarray) -> np.ndarray:
        bh, bw = self.block
        planes = np.frombuffer(self.blosc.decode(data), "<i2").reshape(2, bh, bw)
        return np.ascontiguousarray(Delta2D.decode_array(planes).transpose(1, 2, 0))

    def _unwritten(self) -> np.ndarray:
        return np.full((*self.block, 2), MISSING, np.int16)

    def read(
        self, i: int, wanted: list[Block], index_of: Callable[[str], np.ndarray | None]
    ) -> list[np.ndarray]:
        """The int16 codes ``[bh, bw, 2]`` of blocks ``wanted`` of pair ``i`` (``MISSING``
        where a block was never written), the index of a shard from ``index_of`` (its key;
        :meth:`index` or a cache of it); the blocks of one shard come in one byte-range
        read."""
        if self.per_shard is None:
            chunks = [self._get(self._key((i, br, bc, 0))) for br, bc in wanted]
            return [self._unwritten() if c is None else self._decode(c) for c in chunks]
        nr, nc = self.per_shard
        by_shard: dict[Block, list[int]] = {}
        for k, (br, bc) in enumerate(wanted):
            by_shard.setdefault((br // nr, bc // nc), []).append(k)
        out: list[np.ndarray | None] = [None] * len(wanted)
        for (sr, sc), ks in by_shard.items():
            key = self._key((i, sr, sc, 0))
            index = index_of(key)
            spans = []
            for k in ks:
                br, bc = wanted[k]
                start, length = (0, 0) if index is None else index[br % nr, bc % nc]
                if index is None or start == _NOT_STORED:
                    out[k] = self._unwritten()
                else:
                    spans.append((k, int(start), int(length)))
            if not spans:
                continue
            lo = min(start for _, start, _ in spans)
            hi = max(start + length for _, start, length in spans)
            data = self._get(key, RangeByteRequest(lo, hi))
            if data is None or len(data) != hi - lo:
                raise ValueError(f"flow shard {key} is shorter than its index says")
            for k, start, length in spans:
                out[k] = self._decode(data[start - lo : start - lo + length])
        return out  # type: ignore[return-value]

    def index(self, key: str) -> np.ndarray | None:
        """The ``[rows, cols, 2]`` offsets and lengths of the blocks of shard ``key`` (None if
        the shard was never written), checked against its crc32c."""
        nr, nc = self.per_shard  # type: ignore[misc]
        size = 16 * nr * nc + 4
        data = self._get(key, SuffixByteRequest(size))
        if data is None:
            return None
        body = data[:-4]
        if len(data) != size or google_crc32c.value(body) != int.from_bytes(data[-4:], "little"):
            raise ValueError(f"the index of flow shard {key} is damaged")
        index = np.frombuffer(body, "<u8").reshape(nr, nc, 2)
        index.flags.writeable = False  # kept in TILES, shared by every reader
        return index

    def write(self, i: int, codes: np.ndarray) -> None:
        """Store pair ``i`` (int16 ``[H, W, 2]``) as its shards, as zarr's sharding codec
        would (blocks all ``MISSING`` left out of the shard, a shard of none deleted)."""
        assert self.per_shard is not None
        (bh, bw), (nr, nc) = self.block, self.per_shard
        height, width = codes.shape[:2]
        rows, cols = math.ceil(height / (bh * nr)) * nr, math.ceil(width / (bw * nc)) * nc
        padded = np.full((rows * bh, cols * bw, 2), MISSING, np.int16)
        padded[:height, :width] = codes
        blocks = padded.reshape(rows, bh, cols, bw, 2).transpose(0, 2, 4, 1, 3)  # planes
        unwritten = (blocks == MISSING).all(axis=(2, 3, 4))
        residuals = np.ascontiguousarray(Delta2D.encode_array(blocks)).astype("<i2", copy=False)
        for sr in range(rows // nr):
            for sc in range(cols // nc):
                index = np.full((nr, nc, 2), _NOT_STORED, "<u8")
                parts, offset = [], 0
                for r in range(nr):
                    for c in range(nc):
                        if unwritten[sr * nr + r, sc * nc + c]:
                            continue
                        data = self.blosc.encode(residuals[sr * nr + r, sc * nc + c])
                        index[r, c] = (offset, len(data))
                        parts.append(data)
                        offset += len(data)
                key = self._key((i, sr, sc, 0))
                if not parts:
                    sync(self.store.delete(key))
                    continue
                body = index.tobytes()
                parts += [body, google_crc32c.value(body).to_bytes(4, "little")]
                buffer = _PROTOTYPE.buffer.from_bytes(b"".join(parts))
                store: Any = self.store
                if self.sync_io:
                    store.set_sync(key, buffer)
                else:
                    sync(store.set(key, buffer))


_PROTOTYPE = default_buffer_prototype()


class FlowStore:
    """A video's forward and backward flow, in a folder or any zarr store (see the module
    docstring), and optionally flow between frames further apart.

    ``forward[i]`` maps frame ``i`` to ``i + 1``, ``backward[i]`` frame ``i + 1`` to ``i``.
    ``skips[k]`` is ``(forward_k, backward_k)``, each ``[n_pairs + 1 - k, H, W, 2]``:
    ``forward_k[i]`` maps frame ``i`` to ``i + k`` and ``backward_k[i]`` back
    (``opticalflow.fields.Skips``; empty for a store made without them). Create with
    :meth:`create`, fill with :meth:`write`, finish with :meth:`mark_complete`; read with
    :meth:`open`.
    """

    def __init__(self, group: zarr.Group) -> None:
        attrs = group.attrs.asdict()
        if attrs.get("format") != FORMAT or attrs.get("version") != VERSION:
            raise ValueError(f"not a version-{VERSION} flow store: {attrs.get('format')!r}")
        self._group = group
        self.intervals: tuple[int, ...] = (1, *attrs.get("skips", ()))
        """The frame intervals stored: 1 (``forward`` / ``backward``), then the skips."""
        self._arrays: dict[tuple[Direction, int], zarr.Array] = {
            (d, k): group[_array_name(d, k)]  # type: ignore[misc]
            for k in self.intervals
            for d in DIRECTIONS
        }
        self.identity = _identity(group)
        """Changes whenever the store is written anew (None while incomplete): a cache key."""
        self._flows = {
            key: FlowArray(array, None if self.identity is None else (self.identity, *key))
            for key, array in self._arrays.items()
        }
        self.forward, self.backward = self._flows["forward", 1], self._flows["backward", 1]
        self.skips: dict[int, tuple[FlowArray, FlowArray]] = {
            k: (self._flows["forward", k], self._flows["backward", k]) for k in self.intervals[1:]
        }
        self.n_pairs, self.height, self.width, _ = self.forward.shape
        self._written: dict[tuple[Direction, int], set[int]] = {key: set() for key in self._flows}

    @classmethod
    def create(
        cls,
        path: Location,
        n_pairs: int,
        height: int,
        width: int,
        block: int = DEFAULT_BLOCK,
        overwrite: bool = False,
        skips: Iterable[int] = (),
    ) -> FlowStore:
        """An empty, incomplete store for ``n_pairs`` frame pairs of ``height x width``,
        each pair one shard of ``block x block``-pixel blocks; with ``skips``, flow between
        frames that many apart as well (intervals longer than the video are left out).

        Raises if something exists at ``path`` unless ``overwrite``.
        """
        if n_pairs < 1 or height < 1 or width < 1 or block < 1:
            raise ValueError("n_pairs, height, width and block must be positive")
        kept = sorted({int(k) for k in skips})
        if kept and kept[0] < 2:
            raise ValueError(f"skip intervals must be 2 or more frames, not {kept[0]}")
        kept = [k for k in kept if k <= n_pairs]
        shard = (1, math.ceil(height / block) * block, math.ceil(width / block) * block, 2)
        group = zarr.open_group(_where(path), mode="w" if overwrite else "w-", zarr_format=3)
        for k in (1, *kept):
            for direction in DIRECTIONS:
                group.create_array(
                    _array_name(direction, k),
                    shape=(n_pairs + 1 - k, height, width, 2),
                    chunks=(1, block, block, 2),
                    shards=shard,
                    dtype="int16",
                    fill_value=MISSING,
                    filters=[TransposeCodec(order=(0, 3, 1, 2)), Delta2D()],
                    serializer=BytesCodec(),
                    compressors=[
                        BloscCodec(cname="zstd", clevel=1, shuffle=BloscShuffle.bitshuffle)
                    ],
                    dimension_names=("pair", "row", "col", "component"),
                    attributes={"scale": SCALE if k == 1 else SKIP_SCALE},
                )
        group.attrs.update(
            {
                "format": FORMAT,
                "version": VERSION,
                "scale": SCALE,
                "complete": False,
                "store_id": uuid.uuid4().hex,
                "skips": kept,
            }
        )
        return cls(group)

    @classmethod
    def open(cls, path: Location, require_complete: bool = True) -> FlowStore:
        """Open a store for reading; an incomplete one raises unless ``require_complete`` is
        false (for inspecting what a crashed writer left)."""
        store = cls(zarr.open_group(_where(path), mode="r", zarr_format=3))
        if require_complete and not store.complete:
            raise IncompleteFlowStoreError(f"flow store {path} was never completed")
        return store

    @property
    def complete(self) -> bool:
        return bool(self._group.attrs.get("complete", False))

    def write(self, direction: Direction, i: int, flow: np.ndarray, interval: int = 1) -> int:
        """Store pair ``i`` of ``direction`` (float ``[H, W, 2]``) between frames
        ``interval`` apart; returns how many components were clipped to ``+-MAX_FLOW``."""
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, not {direction!r}")
        if interval not in self.intervals:
            raise ValueError(f"interval {interval} is not stored: {self.intervals}")
        target = self._flows[direction, interval]
        if not 0 <= i < len(target):
            raise IndexError(f"pair {i} is outside 0..{len(target) - 1}")
        if flow.shape != (self.height, self.width, 2):
            raise ValueError(
                f"flow must be {(self.height, self.width, 2)}, got {tuple(flow.shape)}"
            )
        codes, clipped = quantize(flow, target.scale)
        target._write(i, codes)
        self._written[direction, interval].add(i)
        return clipped

    def mark_complete(self) -> None:
        """Record that every pair of every array is stored; raises if this writer has not
        written them all."""
        missing = sum(len(self._flows[key]) - len(done) for key, done in self._written.items())
        if missing:
            raise IncompleteFlowStoreError(f"{missing} flow fields were not written")
        self._group.attrs["complete"] = True

    def nbytes_stored(self) -> int:
        """Bytes the arrays occupy (their chunks and metadata)."""
        return sum(int(array.nbytes_stored()) for array in self._arrays.values())


def _array_name(direction: Direction, interval: int) -> str:
    """``forward`` / ``backward`` for consecutive frames, ``forward_4`` for frames 4 apart."""
    return direction if interval == 1 else f"{direction}_{interval}"


def _where(path: Location) -> str | Store | StorePath:
    """What zarr opens: a local folder by its path, or any zarr store (an object store's:
    ``zarr.storage.ObjectStore``) or place in one."""
    return str(path) if isinstance(path, str | Path) else path


def _identity(group: zarr.Group) -> Hashable:
    """A complete store's name, for the caches of what was read from it: where it is and
    which writing of it this is (its ``store_id``, new at every :meth:`FlowStore.create`; for
    a local store from before that attribute, when it was completed); None while incomplete
    or where neither is known (nothing is cached then)."""
    if not group.attrs.get("complete", False):
        return None
    store = group.store
    written = group.attrs.get("store_id")
    if written is not None:
        return (str(store), group.path, written)
    root = getattr(store, "root", None)
    if root is None:
        return None
    metadata = Path(root) / group.path / "zarr.json"
    return (str(metadata), metadata.stat().st_mtime_ns)
