"""The flow store: the quantisation bound, window reads, clipping, size, crash detection, the
layout (zarr v3 shards of small blocks, read and written without zarr but readable by it), and
stores written in the layout before shards."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import zarr
from zarr.codecs import BloscCodec, BloscShuffle, BytesCodec, TransposeCodec

from opticalflow.engines import compute_video_flow, get_engine
from opticalflow.store import (
    DEFAULT_TILE_CACHE_BYTES,
    FORMAT,
    MAX_ERROR,
    MAX_FLOW,
    MISSING,
    SCALE,
    SKIP_MAX_ERROR,
    TILES,
    VERSION,
    Delta2D,
    FlowStore,
    IncompleteFlowStoreError,
    TileCache,
    dequantize,
    quantize,
)
from scenes.gentle import make_video

H, W, TILE = 50, 70, 16  # edge blocks are partial on purpose


def _random_flow(rng: np.random.Generator, n: int) -> np.ndarray:
    flow = rng.uniform(-MAX_FLOW, MAX_FLOW, (n, H, W, 2)).astype(np.float32)
    flow[:, : H // 2] = rng.normal(0, 4, (n, H // 2, W, 2))  # typical small motion too
    # Worst cases for rounding: exactly half-way between two codes, in both components.
    ties = (rng.integers(-30000, 30000, (n, 5, W, 2)) + 0.5) / SCALE
    flow[:, -5:] = ties.astype(np.float32)
    return flow


def test_round_trip_error_is_within_one_32nd_of_a_pixel(tmp_path: Path) -> None:
    assert MAX_ERROR <= 1 / 32
    rng = np.random.default_rng(0)
    forward, backward = _random_flow(rng, 3), _random_flow(rng, 3)
    store = FlowStore.create(tmp_path / "flow.zarr", 3, H, W, block=TILE)
    for i in range(3):
        assert store.write("forward", i, forward[i]) == 0
        assert store.write("backward", i, backward[i]) == 0
    store.mark_complete()
    store = FlowStore.open(tmp_path / "flow.zarr")
    for stored, original in ((store.forward, forward), (store.backward, backward)):
        for i in range(3):
            got = stored[i]
            assert got.dtype == np.float32 and got.shape == (H, W, 2)
            component = np.abs(got.astype(np.float64) - original[i])
            assert component.max() <= 1 / (2 * SCALE) + 1e-4  # rounding, plus float32 ulps
            assert np.linalg.norm(got.astype(np.float64) - original[i], axis=-1).max() <= 1 / 32
            assert component.max() > 0.9 / (2 * SCALE)  # the ties really were worst cases
    # Stored as int16 codes, not floats.
    meta = json.loads((tmp_path / "flow.zarr" / "forward" / "zarr.json").read_text())
    assert meta["data_type"] == "int16"


def test_window_reads_match_whole_frames_and_read_only_their_blocks(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    flow = rng.normal(0, 5, (4, H, W, 2)).astype(np.float32)
    flow[3, 16:32, 32:48] = np.nan  # a block of nothing: left out of its shard
    store = FlowStore.create(tmp_path / "flow.zarr", 4, H, W, block=TILE)
    for i in range(4):
        store.write("forward", i, flow[i])
        store.write("backward", i, -flow[i])
    store.mark_complete()
    store = FlowStore.open(tmp_path / "flow.zarr")
    assert store.forward.shape == store.backward.shape == (4, H, W, 2) and len(store.forward) == 4
    whole = store.forward[2]
    assert np.array_equal(store.forward[2, 10:37, 5:60], whole[10:37, 5:60])  # spans blocks
    assert np.array_equal(store.forward[2, 49, 69], whole[49, 69])
    assert np.array_equal(store.forward[1:3], np.stack([store.forward[1], whole]))
    assert np.allclose(store.backward[3], -store.forward[3], equal_nan=True)
    assert np.isnan(store.forward[3, 16:32, 32:48]).all()
    assert np.isnan(store.forward[3]).sum() == 16 * 16 * 2
    # One object per pair and direction; damage one block of pair 2 (rows 16..31, cols
    # 32..47): reads elsewhere never touch it, and reading it fails rather than guessing.
    shard = tmp_path / "flow.zarr" / "forward" / "c" / "2" / "0" / "0" / "0"
    assert sorted(p.name for p in shard.parent.iterdir()) == ["0"]
    start, length = _index(shard)[1, 2]
    data = bytearray(shard.read_bytes())
    data[start : start + length] = bytes(length)
    shard.write_bytes(bytes(data))
    TILES.clear()  # the blocks read above are kept decoded; read them from disk again
    store = FlowStore.open(tmp_path / "flow.zarr")
    assert np.array_equal(store.forward[2, 0:16, :], whole[0:16])
    assert np.array_equal(store.forward[2, :, 0:32], whole[:, 0:32])
    with pytest.raises(Exception):  # noqa: B017 - blosc's own error, whatever its type
        store.forward[2, 20:21, 40:41]
    shard.unlink()  # a pair never written reads back as missing
    TILES.clear()
    assert np.isnan(FlowStore.open(tmp_path / "flow.zarr").forward[2]).all()


def _index(shard: Path) -> np.ndarray:
    """``[rows, cols, 2]`` (offset, length) of each block of a shard of a ``(H, W)`` pair."""
    rows, cols = -(-H // TILE), -(-W // TILE)
    body = shard.read_bytes()[-(16 * rows * cols + 4) : -4]
    return np.frombuffer(body, "<u8").reshape(rows, cols, 2).astype(int)


def test_the_layout_is_zarr_sharding_both_ways(tmp_path: Path) -> None:
    # What FlowStore writes, zarr reads; what zarr writes in the same layout (its blocks in
    # another order), FlowStore reads; and a damaged shard index is refused.
    rng = np.random.default_rng(3)
    flow = rng.normal(0, 5, (2, H, W, 2)).astype(np.float32)
    flow[1, :20] = np.nan
    store = FlowStore.create(tmp_path / "flow.zarr", 2, H, W, block=TILE)
    for i in range(2):
        store.write("forward", i, flow[i])
        store.write("backward", i, flow[i])
    store.mark_complete()
    array = zarr.open_array(tmp_path / "flow.zarr" / "forward", mode="r+")
    assert array.shards == (1, 64, 80, 2) and array.chunks == (1, TILE, TILE, 2)
    ours = FlowStore.open(tmp_path / "flow.zarr")
    for i in range(2):
        assert np.array_equal(dequantize(array[i]), ours.forward[i], equal_nan=True)
        assert np.allclose(ours.forward[i], flow[i], atol=MAX_ERROR, equal_nan=True)
    array[0] = quantize(-flow[0])[0]  # zarr's own sharding writer
    TILES.clear()
    again = FlowStore.open(tmp_path / "flow.zarr")
    assert np.allclose(again.forward[0], -flow[0], atol=MAX_ERROR)
    assert np.array_equal(again.forward[0, 3:40, 17:61], dequantize(array[0, 3:40, 17:61]))
    shard = tmp_path / "flow.zarr" / "backward" / "c" / "0" / "0" / "0" / "0"
    data = bytearray(shard.read_bytes())
    data[-10] ^= 1
    shard.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="index of flow shard .* is damaged"):
        FlowStore.open(tmp_path / "flow.zarr").backward[0, 0:1, 0:1]


def _old_store(path: Path, flow: np.ndarray, tile: int = TILE) -> None:
    """A store as written before shards: chunks of one pair by ``tile x tile`` pixels."""
    group = zarr.open_group(path, mode="w-", zarr_format=3)
    for direction, sign in (("forward", 1), ("backward", -1)):
        array = group.create_array(
            direction,
            shape=flow.shape,
            chunks=(1, tile, tile, 2),
            dtype="int16",
            fill_value=MISSING,
            filters=[TransposeCodec(order=(0, 3, 1, 2)), Delta2D()],
            serializer=BytesCodec(),
            compressors=[BloscCodec(cname="zstd", clevel=1, shuffle=BloscShuffle.bitshuffle)],
            dimension_names=("pair", "row", "col", "component"),
        )
        array[:] = quantize(sign * flow)[0]
    group.attrs.update({"format": FORMAT, "version": VERSION, "scale": SCALE, "complete": True})


def test_stores_written_before_shards_are_read_the_same(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    flow = rng.normal(0, 5, (3, H, W, 2)).astype(np.float32)
    _old_store(tmp_path / "old.zarr", flow)
    (tmp_path / "old.zarr" / "forward" / "c" / "1" / "1" / "2" / "0").unlink()
    new = FlowStore.create(tmp_path / "new.zarr", 3, H, W, block=TILE)
    for i in range(3):
        new.write("forward", i, flow[i])
        new.write("backward", i, -flow[i])
    new.mark_complete()
    old, new = FlowStore.open(tmp_path / "old.zarr"), FlowStore.open(tmp_path / "new.zarr")
    zarr_read = zarr.open_array(tmp_path / "old.zarr" / "forward", mode="r")
    TILES.clear()
    for cache in (0, DEFAULT_TILE_CACHE_BYTES):
        TILES.max_bytes = cache
        try:
            for key in (0, 2, (1, slice(10, 40), slice(20, 61)), (2, 49, 69), slice(0, 3)):
                want = dequantize(np.asarray(zarr_read[key]))
                assert np.array_equal(old.forward[key], want, equal_nan=True)
            assert np.isnan(old.forward[1, 16:32, 32:48]).all()  # the chunk removed above
            assert np.array_equal(old.backward[:], new.backward[:])
            assert np.array_equal(old.forward[0], new.forward[0])
        finally:
            TILES.max_bytes = DEFAULT_TILE_CACHE_BYTES
    # A chain of codecs this module does not know is still read, through zarr.
    group = zarr.open_group(tmp_path / "other.zarr", mode="w-", zarr_format=3)
    for direction in ("forward", "backward"):
        group.create_array(direction, data=quantize(flow)[0], chunks=(1, TILE, TILE, 2))
    group.attrs.update({"format": FORMAT, "version": VERSION, "scale": SCALE, "complete": True})
    other = FlowStore.open(tmp_path / "other.zarr")
    assert np.array_equal(other.forward[1, 5:30], new.forward[1, 5:30])


def test_clipping_and_missing_values(tmp_path: Path) -> None:
    store = FlowStore.create(tmp_path / "flow.zarr", 1, H, W, block=TILE)
    flow = np.zeros((H, W, 2), np.float32)
    flow[0, 0] = (MAX_FLOW + 10, -(MAX_FLOW + 0.04))  # beyond the range both ways
    flow[0, 1] = (np.inf, -np.inf)
    flow[0, 2] = (MAX_FLOW, -MAX_FLOW)  # the extremes themselves are not clipped
    flow[0, 3] = (np.nan, 1.0)
    assert store.write("forward", 0, flow) == 4
    got = store.forward[0]
    assert np.allclose(got[0, :3], [[MAX_FLOW, -MAX_FLOW]] * 3, atol=1e-3)
    assert np.isnan(got[0, 3, 0]) and got[0, 3, 1] == 1.0
    assert not np.isnan(got[1:]).any() and (got[1:] == 0).all()
    assert np.isclose(MAX_FLOW, 32767 / SCALE) and MAX_FLOW > 1365


def test_a_store_its_writer_never_finished_is_detected(tmp_path: Path) -> None:
    path = tmp_path / "flow.zarr"
    store = FlowStore.create(path, 3, H, W, block=TILE)
    store.write("forward", 0, np.ones((H, W, 2)))
    store.write("backward", 0, np.ones((H, W, 2)))
    del store  # the worker process dies here
    with pytest.raises(IncompleteFlowStoreError, match="never completed"):
        FlowStore.open(path)
    partial = FlowStore.open(path, require_complete=False)
    assert not partial.complete
    assert np.allclose(partial.forward[0], 1.0) and np.isnan(partial.forward[1]).all()
    # A restarted writer starts over; it cannot mark the store complete with pairs missing.
    store = FlowStore.create(path, 3, H, W, block=TILE, overwrite=True)
    for i in range(3):
        store.write("forward", i, np.zeros((H, W, 2)))
    with pytest.raises(IncompleteFlowStoreError, match="3 flow fields were not written"):
        store.mark_complete()
    for i in range(3):
        store.write("backward", i, np.zeros((H, W, 2)))
    store.mark_complete()
    assert FlowStore.open(path).complete


def test_skips_are_stored_read_and_needed_for_completeness(tmp_path: Path) -> None:
    path = tmp_path / "flow.zarr"
    store = FlowStore.create(path, 5, H, W, block=TILE, skips=(16, 3, 2))
    assert store.intervals == (1, 2, 3)  # 16 is longer than the video's 6 frames
    rng = np.random.default_rng(1)
    written = {}
    for k in store.intervals:
        for direction in ("forward", "backward"):
            for i in range(6 - k):
                written[direction, k, i] = rng.normal(0, 3, (H, W, 2))
                store.write(direction, i, written[direction, k, i], interval=k)
        if k < 3:
            with pytest.raises(IncompleteFlowStoreError):
                store.mark_complete()
    with pytest.raises(IndexError):
        store.write("forward", 3, written["forward", 3, 0], interval=3)  # frames 3 -> 6
    with pytest.raises(ValueError, match="interval 4 is not stored"):
        store.write("forward", 0, written["forward", 3, 0], interval=4)
    store.mark_complete()
    read = FlowStore.open(path)
    assert sorted(read.skips) == [2, 3]
    for k, (forward, backward) in read.skips.items():
        assert forward.shape == backward.shape == (6 - k, H, W, 2)
        for i in range(6 - k):
            for direction, array in (("forward", forward), ("backward", backward)):
                error = np.linalg.norm(array[i] - written[direction, k, i], axis=-1)
                assert MAX_ERROR < error.max() <= SKIP_MAX_ERROR + 1e-6  # coarser, as said
    assert np.linalg.norm(read.forward[2] - written["forward", 1, 2], axis=-1).max() <= MAX_ERROR
    plain = FlowStore.create(tmp_path / "plain.zarr", 5, H, W)
    assert plain.intervals == (1,) and plain.skips == {}  # and so are stores made before skips
    with pytest.raises(ValueError, match="2 or more"):
        FlowStore.create(tmp_path / "bad.zarr", 5, H, W, skips=(1,))


def test_bad_writes_and_paths_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "flow.zarr"
    store = FlowStore.create(path, 2, H, W, block=TILE)
    with pytest.raises(ValueError, match="direction"):
        store.write("sideways", 0, np.zeros((H, W, 2)))  # type: ignore[arg-type]
    with pytest.raises(IndexError):
        store.write("forward", 2, np.zeros((H, W, 2)))
    with pytest.raises(ValueError, match=r"\(50, 70, 2\)"):
        store.write("forward", 0, np.zeros((W, H, 2)))
    with pytest.raises(Exception, match="exist|contain"):
        FlowStore.create(path, 2, H, W)
    with pytest.raises(ValueError, match="positive"):
        FlowStore.create(tmp_path / "other.zarr", 0, H, W)


def test_delta2d_is_lossless_including_wraparound() -> None:
    rng = np.random.default_rng(2)
    x = rng.integers(-32768, 32768, (2, 2, 33, 17), dtype=np.int16)
    x[0, 0, :3, 0] = [32767, -32768, 32767]
    r = Delta2D.encode_array(x)
    assert r.dtype == np.int16
    assert np.array_equal(Delta2D.decode_array(r), x)
    smooth = (np.add.outer(np.arange(40), 2 * np.arange(30)) * 3).astype(np.int16)
    assert (Delta2D.encode_array(smooth)[1:, 1:] == 0).all()  # a plane costs nothing
    assert MISSING == -32768


def test_video_flow_into_a_store_is_complete_and_compact(tmp_path: Path) -> None:
    # One 1080p pair of synthetic video through the default engine: within the bound of the
    # engine's own output, and small enough for 249 pairs to stay under 0.5 GB.
    video = make_video(0, n_frames=2, height=1080, width=1920, exiting_objects=0)
    engine = get_engine()
    store = FlowStore.create(tmp_path / "flow.zarr", 1, 1080, 1920)
    compute_video_flow(video.iter_frames(), engine, store)
    store = FlowStore.open(tmp_path / "flow.zarr")
    a, b = video.frame(0), video.frame(1)
    for stored, direct in (
        (store.forward[0], engine.compute(a, b)),
        (store.backward[0], engine.compute(b, a)),
    ):
        assert np.linalg.norm(stored - direct, axis=-1).max() <= MAX_ERROR + 1e-4
    size = store.nbytes_stored()
    files = sum(p.stat().st_size for p in (tmp_path / "flow.zarr").rglob("*") if p.is_file())
    assert size <= files < size + 1000  # nbytes_stored counts what is on disk
    assert size * 249 < 0.5e9


def test_decoded_tiles_are_kept_bounded_and_never_stale(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)

    def write(flow: np.ndarray) -> FlowStore:
        store = FlowStore.create(tmp_path / "f.zarr", 2, H, W, block=TILE, overwrite=True)
        for i in range(2):
            store.write("forward", i, flow[i])
            store.write("backward", i, flow[i])
        store.mark_complete()
        return FlowStore.open(tmp_path / "f.zarr")

    TILES.clear()
    first = rng.normal(0, 3, (2, H, W, 2)).astype(np.float32)
    store = write(first)
    window = store.forward[1, 20:30, 40:50]
    (tmp_path / "f.zarr" / "forward" / "c" / "1" / "0" / "0" / "0").unlink()
    assert np.array_equal(store.forward[1, 20:30, 40:50], window)  # kept decoded: no read
    assert TILES.nbytes > 0
    time.sleep(0.01)  # a store written anew is another store, whatever was kept of the old
    second = write(first + 1.0)
    assert np.allclose(second.forward[1, 20:30, 40:50], window + 1.0, atol=MAX_ERROR)
    small = TileCache(max_bytes=3 * TILE * TILE * 2 * 2)  # room for three blocks
    for k in range(5):
        small.put(k, np.zeros((TILE, TILE, 2), np.int16))
    assert small.get(0) is None and small.get(4) is not None and small.nbytes <= small.max_bytes
