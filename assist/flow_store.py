"""Compact, chunked storage of a video's forward and backward optical flow.

A 250-frame 1080p video has 249 frame pairs; as float32 its flow is 4.1 GB per direction. The
track assist needs all of it but reads it in pieces (a few frames, a window around a point),
so it is stored here as a zarr v3 group with two arrays, ``forward`` and ``backward``, each of
logical shape ``[n_pairs, H, W, 2]`` (``flow[i, row, col] = (dx, dy)``, DESIGN.md), chunked as
one frame pair by ``tile x tile`` pixels, so a reader touches only the tiles it needs.

Encoding (lossy only in the first step, and within a proven bound):

1. **Fixed point**: ``round(flow * SCALE)`` as int16 with ``SCALE = 24`` units per pixel.
   Rounding moves each component by at most ``1/48`` px, so every flow *vector* moves by at
   most ``sqrt(2) / 48 = 0.0295 < 1/32`` px. Components beyond ``MAX_FLOW = 32767 / 24 =
   1365.29`` px (in either direction) are clipped to it; :meth:`FlowStore.write` returns how
   many were. NaN is stored as ``MISSING`` (-32768), which is also the fill value: a tile
   never written reads back as NaN, never as a plausible zero flow.
2. **Lossless**: components are split into planes (transpose) and each plane of a tile is
   replaced by its 2-D planar prediction residual ``x[r, c] - x[r, c-1] - x[r-1, c] +
   x[r-1, c-1]`` (:class:`Delta2D`; smooth flow leaves small residuals), then bit-shuffled
   and zstd-compressed by blosc. DIS flow of 1080p synthetic video takes 1.05-1.38 MB per
   frame pair for both directions (0.26-0.34 GB for a 250-frame video; the noisier end is
   sensor noise plus JPEG), against 16.6 MB as int16 and 33 MB as float32; see
   ``benchmarks/flow_speed.py``.

A store is created with ``complete = false`` in its attributes; :meth:`FlowStore.mark_complete`
sets it once every pair of both directions has been written, so a store left half-written by
a crash is recognised (:meth:`FlowStore.open` refuses it unless asked not to).
"""

from __future__ import annotations

import asyncio
import threading
from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np
import zarr
from zarr.abc.codec import ArrayArrayCodec
from zarr.codecs import BloscCodec, BloscShuffle, BytesCodec, TransposeCodec
from zarr.core.array_spec import ArraySpec
from zarr.core.buffer import NDBuffer
from zarr.registry import register_codec

from assist.flow import Direction

DIRECTIONS: tuple[Direction, ...] = ("forward", "backward")

SCALE = 24  # int16 units per pixel
MAX_FLOW = 32767 / SCALE  # largest storable component, px
MISSING = -32768  # int16 code for "no value" (NaN)
MAX_ERROR = np.sqrt(2) / (2 * SCALE)  # bound on the quantisation error of a flow vector, px
DEFAULT_TILE = 256
DEFAULT_TILE_CACHE_BYTES = 256 * 2**20
FORMAT = "tapvid-annotator/flow"
VERSION = 1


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
        return np.cumsum(np.cumsum(r, axis=-2, dtype=r.dtype), axis=-1, dtype=r.dtype)

    async def _encode_single(self, chunk: NDBuffer, chunk_spec: ArraySpec) -> NDBuffer:
        out = await asyncio.to_thread(self.encode_array, np.asarray(chunk.as_ndarray_like()))
        return chunk_spec.prototype.nd_buffer.from_ndarray_like(out)

    async def _decode_single(self, chunk: NDBuffer, chunk_spec: ArraySpec) -> NDBuffer:
        out = await asyncio.to_thread(self.decode_array, np.asarray(chunk.as_ndarray_like()))
        return chunk_spec.prototype.nd_buffer.from_ndarray_like(out)

    def compute_encoded_size(self, input_byte_length: int, _chunk_spec: ArraySpec) -> int:
        return input_byte_length


register_codec(Delta2D.name, Delta2D)


def quantize(flow: np.ndarray) -> tuple[np.ndarray, int]:
    """Flow (float, any shape) -> int16 fixed point, and the number of clipped components."""
    scaled = np.multiply(flow, SCALE, dtype=np.float32)
    missing = np.isnan(scaled)
    clipped = int(np.count_nonzero(np.abs(scaled) > 32767))
    np.rint(scaled, out=scaled)
    np.clip(scaled, -32767, 32767, out=scaled)
    if missing.any():
        scaled[missing] = 0
    codes = scaled.astype(np.int16)
    codes[missing] = MISSING
    return codes, clipped


def dequantize(codes: np.ndarray) -> np.ndarray:
    """int16 fixed point -> float32 pixels, NaN where ``MISSING``."""
    flow = codes.astype(np.float32)
    flow /= SCALE
    flow[codes == MISSING] = np.nan
    return flow


class TileCache:
    """Decoded chunks (one frame pair by one tile, int16 codes) of every open store in the
    process, least recently used dropped beyond ``max_bytes``. Thread-safe.

    Decoding a chunk costs a millisecond or two, and a save reads the same ones again and
    again (the frames around the keyframes it changed, the propagation after the last one),
    so keeping them turns a save on a long video from seconds into milliseconds."""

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


class FlowArray:
    """One direction's flow, read as float32 ``[n_pairs, H, W, 2]`` in pixels.

    Indexing is numpy basic indexing on that shape: ``a[i]`` is pair ``i`` ``[H, W, 2]``,
    ``a[i, r0:r1, c0:c1]`` a window, ``a[i0:i1]`` several pairs. Only the chunks (one pair by
    one tile) that the key touches are read and decoded, and decoded chunks are kept in
    :data:`TILES` under ``name`` (which must change when the store is written anew).
    """

    def __init__(self, array: zarr.Array, name: Hashable = None) -> None:
        self._array = array
        self._name = name
        self._tile = array.chunks[1:3]

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return tuple(self._array.shape)  # type: ignore[return-value]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        window = _window(key, self.shape) if self._name is not None else None
        if window is None or TILES.max_bytes <= 0:
            return dequantize(np.asarray(self._array[key]))
        pairs, (r0, r1), (c0, c1), squeeze = window
        th, tw = self._tile
        out = np.empty((len(pairs), r1 - r0, c1 - c0, 2), np.int16)
        for k, i in enumerate(pairs):
            for tr in range(r0 // th, (r1 - 1) // th + 1):
                for tc in range(c0 // tw, (c1 - 1) // tw + 1):
                    tile = self._tile_codes(i, tr, tc)
                    y0, x0 = max(r0, tr * th), max(c0, tc * tw)
                    y1, x1 = min(r1, (tr + 1) * th), min(c1, (tc + 1) * tw)
                    out[k, y0 - r0 : y1 - r0, x0 - c0 : x1 - c0] = tile[
                        y0 - tr * th : y1 - tr * th, x0 - tc * tw : x1 - tc * tw
                    ]
        return dequantize(out[0] if squeeze else out)

    def _tile_codes(self, i: int, tr: int, tc: int) -> np.ndarray:
        key = (self._name, i, tr, tc)
        tile = TILES.get(key)
        if tile is None:
            th, tw = self._tile
            tile = np.asarray(self._array[i, tr * th : (tr + 1) * th, tc * tw : (tc + 1) * tw])
            tile.flags.writeable = False  # shared by every reader
            TILES.put(key, tile)
        return tile


def _window(key: Any, shape: tuple[int, ...]) -> tuple[range, tuple, tuple, bool] | None:
    """``(pairs, (r0, r1), (c0, c1), one pair)`` for the keys :class:`FlowArray` serves from
    tiles (``i``, ``i0:i1``, with optional unit-step row and column slices), else None."""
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


class FlowStore:
    """A video's forward and backward flow on disk (see the module docstring).

    ``forward[i]`` maps frame ``i`` to ``i + 1``, ``backward[i]`` frame ``i + 1`` to ``i``.
    Create with :meth:`create`, fill with :meth:`write`, finish with :meth:`mark_complete`;
    read with :meth:`open`.
    """

    def __init__(self, group: zarr.Group) -> None:
        attrs = group.attrs.asdict()
        if attrs.get("format") != FORMAT or attrs.get("version") != VERSION:
            raise ValueError(f"not a version-{VERSION} flow store: {attrs.get('format')!r}")
        self._group = group
        self._arrays: dict[Direction, zarr.Array] = {d: group[d] for d in DIRECTIONS}  # type: ignore[misc]
        self.forward = FlowArray(self._arrays["forward"], _tile_name(group, "forward"))
        self.backward = FlowArray(self._arrays["backward"], _tile_name(group, "backward"))
        self.n_pairs, self.height, self.width, _ = self.forward.shape
        self._written: dict[Direction, set[int]] = {d: set() for d in DIRECTIONS}

    @classmethod
    def create(
        cls,
        path: str | Path,
        n_pairs: int,
        height: int,
        width: int,
        tile: int = DEFAULT_TILE,
        overwrite: bool = False,
    ) -> FlowStore:
        """An empty, incomplete store for ``n_pairs`` frame pairs of ``height x width``.

        Raises if something exists at ``path`` unless ``overwrite``.
        """
        if n_pairs < 1 or height < 1 or width < 1 or tile < 1:
            raise ValueError("n_pairs, height, width and tile must be positive")
        group = zarr.open_group(str(path), mode="w" if overwrite else "w-", zarr_format=3)
        for direction in DIRECTIONS:
            group.create_array(
                direction,
                shape=(n_pairs, height, width, 2),
                chunks=(1, tile, tile, 2),
                dtype="int16",
                fill_value=MISSING,
                filters=[TransposeCodec(order=(0, 3, 1, 2)), Delta2D()],
                serializer=BytesCodec(),
                compressors=[BloscCodec(cname="zstd", clevel=1, shuffle=BloscShuffle.bitshuffle)],
                dimension_names=("pair", "row", "col", "component"),
            )
        group.attrs.update(
            {"format": FORMAT, "version": VERSION, "scale": SCALE, "complete": False}
        )
        return cls(group)

    @classmethod
    def open(cls, path: str | Path, require_complete: bool = True) -> FlowStore:
        """Open a store for reading; an incomplete one raises unless ``require_complete`` is
        false (for inspecting what a crashed writer left)."""
        store = cls(zarr.open_group(str(path), mode="r", zarr_format=3))
        if require_complete and not store.complete:
            raise IncompleteFlowStoreError(f"flow store {path} was never completed")
        return store

    @property
    def complete(self) -> bool:
        return bool(self._group.attrs.get("complete", False))

    def write(self, direction: Direction, i: int, flow: np.ndarray) -> int:
        """Store pair ``i`` of ``direction`` (float ``[H, W, 2]``); returns how many
        components were clipped to ``+-MAX_FLOW``."""
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, not {direction!r}")
        if not 0 <= i < self.n_pairs:
            raise IndexError(f"pair {i} is outside 0..{self.n_pairs - 1}")
        if flow.shape != (self.height, self.width, 2):
            raise ValueError(
                f"flow must be {(self.height, self.width, 2)}, got {tuple(flow.shape)}"
            )
        codes, clipped = quantize(flow)
        self._arrays[direction][i] = codes
        self._written[direction].add(i)
        return clipped

    def mark_complete(self) -> None:
        """Record that every pair of both directions is stored; raises if this writer has
        not written them all."""
        missing = sum(self.n_pairs - len(self._written[d]) for d in DIRECTIONS)
        if missing:
            raise IncompleteFlowStoreError(f"{missing} flow fields were not written")
        self._group.attrs["complete"] = True

    def nbytes_stored(self) -> int:
        """Bytes the two arrays occupy (their chunks and metadata)."""
        return sum(int(array.nbytes_stored()) for array in self._arrays.values())


def _tile_name(group: zarr.Group, direction: Direction) -> Hashable:
    """The name of a complete store's tiles in :data:`TILES`: its location and when it was
    completed (a store written anew gets a new name); None (no caching) while incomplete."""
    if not group.attrs.get("complete", False):
        return None
    store = group.store
    root = getattr(store, "root", None)
    if root is None:
        return None
    metadata = Path(root) / group.path / "zarr.json"
    return (str(metadata), metadata.stat().st_mtime_ns, direction)
