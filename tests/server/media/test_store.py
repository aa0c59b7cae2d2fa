"""The media store's two backends, a local folder and S3 (SeaweedFS, ``tests/s3.py``), through
the same tests: what every caller of ``server.media.store.MediaStore`` relies on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from opticalflow.store import MAX_ERROR, FlowStore, IncompleteFlowStoreError
from server.config import Settings
from server.ingest import IngestError, Limits, decode_to_frames
from server.media import LocalMedia, MediaStore, S3Media, decode_frame, open_media
from server.media.s3 import parse_s3_url
from server.media.store import safe_name
from tests.media_samples import make_frames, write_png_zip
from tests.s3 import S3Server

LIMITS = Limits(max_bytes=2**26, max_pixels=10**7, max_decoded=2**30)


@pytest.fixture(params=["local", "s3"])
def media(request: pytest.FixtureRequest, tmp_path: Path) -> MediaStore:
    if request.param == "local":
        return LocalMedia(tmp_path / "media")
    s3: S3Server = request.getfixturevalue("s3")
    return S3Media(s3.media_url(), endpoint_url=s3.endpoint_url, scratch=tmp_path / "scratch")


def _file(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def _upload(media: MediaStore, suffix: str, data: bytes) -> Path:
    return _file(media.new_upload_path(suffix), data)


def _ingest(media: MediaStore, video_id: int, tmp_path: Path, n: int = 5, **options: object):  # noqa: ANN202
    """Decode a zip of ``n`` frames as an ingest does; return the frames and the result."""
    frames = make_frames(n, 32, 40)
    source = write_png_zip(frames, tmp_path / f"clip{video_id}.zip")
    settings = {"max_height": 1080, "max_frames": 100, "jpeg_quality": 95, "image_fps": 25.0}
    with media.writing_frames(video_id) as folder:
        result = decode_to_frames(source, folder, limits=LIMITS, **{**settings, **options})
    return frames, result


def test_a_source_is_stored_once_fetched_as_a_file_and_replaced(media: MediaStore) -> None:
    upload = _upload(media, ".mp4", b"first")
    assert upload.parent == media.scratch / "uploads"
    media.store_source(1, upload, ".mp4")
    assert not upload.exists()  # consumed
    with media.fetch_source(1) as source:
        assert (source.name, source.read_bytes()) == ("source.mp4", b"first")
    media.store_source(1, _upload(media, ".zip", b"second"), ".zip")  # the id given again
    with media.fetch_source(1) as source:
        assert (source.name, source.read_bytes()) == ("source.zip", b"second")
    with pytest.raises(FileNotFoundError), media.fetch_source(2):
        pass


def test_decoded_frames_are_stored_and_read_back_in_order(
    media: MediaStore, tmp_path: Path
) -> None:
    frames, result = _ingest(media, 1, tmp_path)
    assert result.n_frames == 5
    stored = list(media.read_frames(1, 5, "jpg"))
    assert stored[2] == media.read_frame(1, 2, "jpg")
    for t, data in enumerate(stored):
        error = np.abs(decode_frame(data, "frame").astype(int) - frames[t].astype(int)).mean()
        assert error < 3, f"frame {t} is not the source's frame {t}"
    with pytest.raises(FileNotFoundError):
        media.read_frame(1, 5, "jpg")
    with pytest.raises(FileNotFoundError):
        media.read_frame(1, 0, "png")
    assert list(media.scratch.glob("work/*")) == []  # the working folder is gone


def test_an_ingest_that_fails_stores_no_frame(media: MediaStore, tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="longer than 3 frames"):
        _ingest(media, 1, tmp_path, n=5, max_frames=3)
    with pytest.raises(FileNotFoundError):
        media.read_frame(1, 0, "jpg")
    assert list(media.scratch.glob("work/*")) == []


def test_staged_frames_replace_a_videos_frames(media: MediaStore, tmp_path: Path) -> None:
    _ingest(media, 1, tmp_path, n=5)
    staged = tmp_path / "staging" / "0"
    _file(staged / "000000.png", b"png 0")
    _file(staged / "000001.png", b"png 1")
    media.store_frames(1, staged)  # as an import does
    assert not staged.exists()
    assert [media.read_frame(1, t, "png") for t in (0, 1)] == [b"png 0", b"png 1"]
    with pytest.raises(FileNotFoundError):
        media.read_frame(1, 0, "jpg")  # the ingest's frames went


def test_removing_a_video_removes_its_media_and_no_other_videos(
    media: MediaStore, tmp_path: Path
) -> None:
    for video_id in (1, 10):
        media.store_source(video_id, _upload(media, ".mp4", b"source"), ".mp4")
        _ingest(media, video_id, tmp_path, n=2)
    store = FlowStore.create(media.flow_location(1), 1, 32, 40)
    store.write("forward", 0, np.zeros((32, 40, 2), np.float32))
    media.remove_video(1)  # videos/1 is a prefix of videos/10 as a string, not as a folder
    with pytest.raises(FileNotFoundError), media.fetch_source(1):
        pass
    with pytest.raises(FileNotFoundError):
        media.read_frame(1, 0, "jpg")
    with pytest.raises(FileNotFoundError):
        FlowStore.open(media.flow_location(1), require_complete=False)
    with media.fetch_source(10) as source:
        assert source.read_bytes() == b"source"
    assert len(list(media.read_frames(10, 2, "jpg"))) == 2


def test_flow_is_written_and_read_in_blocks(media: MediaStore) -> None:
    rng = np.random.default_rng(0)
    flow = rng.normal(0, 3, (3, 2, 70, 90, 2)).astype(np.float32)  # pair, direction
    store = FlowStore.create(media.flow_location(4), 3, 70, 90, block=32)
    for i in range(3):
        store.write("forward", i, flow[i, 0])
        store.write("backward", i, flow[i, 1])
    with pytest.raises(IncompleteFlowStoreError):
        FlowStore.open(media.flow_location(4))
    store.mark_complete()
    read = FlowStore.open(media.flow_location(4))
    assert read.forward._layout is not None  # blocks by range reads, not zarr's whole chunks
    window = read.forward[1, 30:34, 60:62]
    assert np.abs(window - flow[1, 0, 30:34, 60:62]).max() <= MAX_ERROR + 1e-6
    assert np.abs(read.backward[2] - flow[2, 1]).max() <= MAX_ERROR + 1e-6
    assert (
        read.identity is not None
        and read.identity == FlowStore.open(media.flow_location(4)).identity
    )

    again = FlowStore.create(media.flow_location(4), 3, 70, 90, overwrite=True)  # a re-run
    for i in range(3):
        again.write("forward", i, -flow[i, 0])
        again.write("backward", i, -flow[i, 1])
    again.mark_complete()
    rewritten = FlowStore.open(media.flow_location(4))
    assert rewritten.identity != read.identity  # caches keyed by it see the new flow
    assert np.abs(rewritten.forward[1, 30:34, 60:62] + flow[1, 0, 30:34, 60:62]).max() < 0.05
    media.remove_flow(4)
    with pytest.raises(FileNotFoundError):
        FlowStore.open(media.flow_location(4))


def test_an_export_is_written_stored_streamed_and_removed(media: MediaStore) -> None:
    with media.writing_export(3) as folder:
        _file(folder / "project-1-tapvid-davis-256.pkl", b"x" * 3_000_000)
    stored = media.export_file(3, "project-1-tapvid-davis-256.pkl")
    assert stored is not None and stored.size == 3_000_000
    assert b"".join(stored.chunks()) == b"x" * 3_000_000
    assert (stored.path is not None) == isinstance(media, LocalMedia)
    with media.writing_export(3) as folder:  # a re-run replaces the first run's files
        _file(folder / "project-1-tapvid-davis-native.pkl", b"second")
    assert media.export_file(3, "project-1-tapvid-davis-256.pkl") is None
    assert media.export_file(4, "project-1-tapvid-davis-native.pkl") is None
    media.remove_export(3)
    assert media.export_file(3, "project-1-tapvid-davis-native.pkl") is None
    assert list(media.scratch.glob("work/*")) == []


def test_an_import_is_stored_fetched_and_removed(media: MediaStore, tmp_path: Path) -> None:
    media.store_import(5, _upload(media, ".pkl", b"pickle"), "source.pkl")
    with media.fetch_import(5) as folder:
        assert (folder / "source.pkl").read_bytes() == b"pickle"
        _file(folder / "staging" / "0" / "000000.png", b"staged")  # the job may write there
    shards = media.new_upload_path("")
    for name in ("0000_of_0002.pkl", "0001_of_0002.pkl"):
        _file(shards / name, name.encode())
    media.store_import(5, shards, "shards")  # a kinetics folder, from the CLI
    assert not shards.exists()
    with media.fetch_import(5) as folder:
        assert sorted(p.name for p in (folder / "shards").iterdir()) == [
            "0000_of_0002.pkl",
            "0001_of_0002.pkl",
        ]
        assert not (folder / "source.pkl").exists()
    media.remove_import(5)
    with media.fetch_import(5) as folder:
        assert not (folder / "shards").exists()


def test_no_name_reaches_outside_the_store(media: MediaStore) -> None:
    for bad in ("/../../x", "/x"):
        with pytest.raises(ValueError):
            media.store_source(1, _upload(media, ".mp4", b"x"), bad)
    with pytest.raises(ValueError):
        media.read_frame(1, 0, "../../x")
    with pytest.raises(ValueError):
        media.export_file(1, "../../videos/1/source.mp4")
    with pytest.raises(ValueError):
        media.store_import(1, _upload(media, ".pkl", b"x"), "../x")
    assert media.new_upload_path("/../../etc").parent == media.scratch / "uploads"


def test_safe_names_are_plain_file_names() -> None:
    for name in ("source.mp4", "000001.jpg", "0000_of_0010.pkl", "project-1-tapvid-davis-256.pkl"):
        assert safe_name(name) == name
    for name in ("", ".", "..", "../x", "a/b", ".hidden", "a\\b", "a b", "x" * 256):
        with pytest.raises(ValueError):
            safe_name(name)


def test_the_media_url_names_the_backend(tmp_path: Path) -> None:
    local = open_media(Settings.from_env(env={}, data_dir=tmp_path))
    assert isinstance(local, LocalMedia) and local.root == (tmp_path / "media").resolve()
    s3 = open_media(
        Settings.from_env(
            env={"TAPVID_MEDIA_URL": "s3://bucket/a/b", "TAPVID_S3_ENDPOINT_URL": "http://h:1"},
            data_dir=tmp_path,
        )
    )
    assert isinstance(s3, S3Media) and (s3.bucket, s3.prefix) == ("bucket", "a/b")
    assert s3.scratch == (tmp_path / "scratch").resolve()
    assert parse_s3_url("s3://bucket") == ("bucket", "")
    for bad in ("http://bucket/x", "s3://", "s3://bucket/../x", "/srv/media", "s3://b/x?y=1"):
        with pytest.raises(ValueError, match="s3://BUCKET/PREFIX|plain file name"):
            parse_s3_url(bad)


def test_a_bucket_that_cannot_be_used_is_a_clear_error(s3: S3Server, tmp_path: Path) -> None:
    media = S3Media(
        "s3://no-such-bucket/x", endpoint_url=s3.endpoint_url, scratch=tmp_path / "scratch"
    )
    with pytest.raises(ValueError, match="s3://no-such-bucket/x cannot be used"):
        media.check()


_HOLD_A_SOURCE = """
import sys, time
from pathlib import Path
from server.media import S3Media
media = S3Media(sys.argv[1], endpoint_url=sys.argv[2], scratch=Path(sys.argv[3]))
with media.fetch_source(1) as source:
    print(source, flush=True)
    time.sleep(120)
"""


def test_the_scratch_is_swept_of_what_killed_processes_left(s3: S3Server, tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys

    url, scratch = s3.media_url(), tmp_path / "scratch"
    media = S3Media(url, endpoint_url=s3.endpoint_url, scratch=scratch)
    media.store_source(1, _upload(media, ".mp4", b"a source"), ".mp4")
    command = [sys.executable, "-c", _HOLD_A_SOURCE, url, s3.endpoint_url, str(scratch)]
    holders = [subprocess.Popen(command, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        # Two processes fetch the source into working folders; one is killed there.
        killed, alive = (Path(p.stdout.readline().strip()).parent for p in holders)  # type: ignore[union-attr]
        holders[0].send_signal(signal.SIGKILL)
        holders[0].wait()
        old, stale = 1e9, _upload(media, ".mp4", b"a day old")
        for path in (killed, alive, stale):
            os.utime(path, (old, old))
        fresh = _upload(media, ".mp4", b"being received")
        assert media.sweep_scratch() == 2
        assert not killed.exists() and not killed.with_name(killed.name + ".lock").exists()
        assert not stale.exists() and fresh.exists()
        assert (alive / "source.mp4").read_bytes() == b"a source"  # still in use: kept
        assert media.sweep_scratch() == 0
    finally:
        for holder in holders:
            holder.kill()
            holder.wait()
    assert media.sweep_scratch() == 1  # its holder is gone too
    assert list((scratch / "work").iterdir()) == [] and fresh.exists()
