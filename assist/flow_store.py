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


class FlowArray:
    """One direction's flow, read as float32 ``[n_pairs, H, W, 2]`` in pixels.

    Indexing is numpy basic indexing on that shape: ``a[i]`` is pair ``i`` ``[H, W, 2]``,
    ``a[i, r0:r1, c0:c1]`` a window, ``a[i0:i1]`` several pairs. Only the chunks (one pair by
    one tile) that the key touches are read and decoded.
    """

    def __init__(self, array: zarr.Array) -> None:
        self._array = array

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return tuple(self._array.shape)  # type: ignore[return-value]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        return dequantize(np.asarray(self._array[key]))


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
        self.forward = FlowArray(self._arrays["forward"])
        self.backward = FlowArray(self._arrays["backward"])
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
