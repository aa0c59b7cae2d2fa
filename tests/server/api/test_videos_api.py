"""Uploading videos over HTTP, ingest to ``ready``, frames, every kind of bad upload, and
deleting a video."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
from sqlalchemy import func, select, update

from server.config import Settings
from server.db.models import Job, Video
from tests.live import LiveServer
from tests.media_samples import decode_jpeg, make_frames, png, write_png_zip, write_video, zip_bytes

FRAMES = make_frames(12, 48, 64)


def _stored_nothing(service: LiveServer, videos_before: int = 0) -> None:
    media = service.settings.media_root
    assert list((media / "uploads").iterdir()) == []
    assert len(list((media / "videos").iterdir())) == videos_before
    with service.client("lead") as client:
        assert len(client.get(f"/api/projects/{service.project_id}/videos").json()) == videos_before


def _check_frames(service: LiveServer, video: dict, frames: np.ndarray, tolerance: float) -> None:
    with service.client("annotator") as client:
        for t in range(len(frames)):
            response = client.get(f"/api/videos/{video['id']}/frames/{t}")
            assert response.status_code == 200
            assert response.headers["content-type"] == "image/jpeg"
            image = decode_jpeg(response.content)
            assert image.shape == frames[t].shape
            errors = [np.abs(image.astype(int) - f.astype(int)).mean() for f in frames]
            assert errors[t] < tolerance and int(np.argmin(errors)) == t


def test_upload_mp4_and_zip_then_serve_frames(service: LiveServer, tmp_path: Path) -> None:
    mp4 = write_video(FRAMES, tmp_path / "clip.mp4")
    response = service.upload(mp4)
    assert response.status_code == 202, response.text
    assert response.json()["status"] == "queued"
    video = service.wait_video(response.json()["id"])
    assert video["status"] == "ready", video
    assert (video["n_frames"], video["width"], video["height"]) == (12, 64, 48)
    assert video["fps"] == pytest.approx(25, rel=0.05)
    assert video["progress"] == 1.0 and video["error"] is None
    _check_frames(service, video, FRAMES, tolerance=6)

    zipped = write_png_zip(FRAMES, tmp_path / "frames.zip")
    video2 = service.wait_video(service.upload(zipped).json()["id"])
    assert video2["status"] == "ready", video2
    assert video2["n_frames"] == 12 and video2["fps"] == service.settings.image_fps
    _check_frames(service, video2, FRAMES, tolerance=2)

    with service.client("reviewer") as client:
        listed = client.get(f"/api/projects/{service.project_id}/videos").json()
        assert [v["name"] for v in listed] == ["clip.mp4", "frames.zip"]


def test_frame_caching_and_range(service: LiveServer, tmp_path: Path) -> None:
    video = service.wait_video(
        service.upload(write_png_zip(FRAMES[:3], tmp_path / "f.zip")).json()["id"]
    )
    with service.client("annotator") as client:
        first = client.get(f"/api/videos/{video['id']}/frames/0")
        assert "immutable" in first.headers["cache-control"]
        etag = first.headers["etag"]
        again = client.get(f"/api/videos/{video['id']}/frames/0", headers={"If-None-Match": etag})
        assert again.status_code == 304 and again.content == b""
        for t in (-1, 3, 99):
            response = client.get(f"/api/videos/{video['id']}/frames/{t}")
            assert response.status_code == 404 and "outside" in response.json()["detail"]
        assert client.get("/api/videos/999/frames/0").status_code == 404


@pytest.mark.parametrize(
    ("name", "content", "status", "message"),
    [
        ("notes.txt", b"plain text, not a video\n" * 20, 415, "unsupported"),
        ("escape.zip", zip_bytes({"../../etc/0001.png": png(FRAMES[0])}), 400, "outside"),
        ("empty.zip", zip_bytes({"readme.md": b"# nothing"}), 422, "no images"),
        ("empty.mp4", b"", 422, "could not be decoded"),
    ],
)
def test_bad_uploads_are_refused_and_store_nothing(
    service: LiveServer, tmp_path: Path, name: str, content: bytes, status: int, message: str
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    response = service.upload(path)
    assert response.status_code == status, response.text
    assert message in response.json()["detail"]
    _stored_nothing(service)


def test_corrupt_mp4_is_refused(service: LiveServer, tmp_path: Path) -> None:
    data = write_video(FRAMES, tmp_path / "ok.mp4").read_bytes()
    (tmp_path / "broken.mp4").write_bytes(data[: len(data) // 3])
    response = service.upload(tmp_path / "broken.mp4")
    assert response.status_code == 422 and "broken.mp4" in response.json()["detail"]
    assert str(service.settings.data_dir) not in response.json()["detail"]  # no server paths
    (tmp_path / "noise.mp4").write_bytes(b"not a video at all" * 100)
    response = service.upload(tmp_path / "noise.mp4")
    assert response.status_code == 422, response.text
    assert "could not be decoded" in response.json()["detail"]
    assert str(service.settings.data_dir) not in response.json()["detail"]
    _stored_nothing(service)


def test_video_that_fails_while_decoding_ends_failed_with_nothing_stored(
    service: LiveServer, tmp_path: Path
) -> None:
    entries = {"0.png": png(FRAMES[0]), "1.png": png(make_frames(1, 32, 32)[0])}
    (tmp_path / "mixed.zip").write_bytes(zip_bytes(entries))
    response = service.upload(tmp_path / "mixed.zip")
    assert response.status_code == 202
    video = service.wait_video(response.json()["id"])
    assert video["status"] == "failed" and "the first image is 64x48" in video["error"]
    assert not (service.settings.media_root / "videos" / str(video["id"])).exists()
    with service.client("annotator") as client:
        assert client.get(f"/api/videos/{video['id']}/frames/0").status_code == 409


def test_oversized_upload(database_url: str, tmp_path: Path) -> None:
    settings = Settings.from_env(
        env={},
        data_dir=tmp_path / "data",
        database_url=database_url,
        max_upload_mb=1,
        argon2_time_cost=1,
        argon2_memory_kib=8192,
    )
    with LiveServer(settings) as live:
        live.seed()
        big = tmp_path / "big.mp4"
        big.write_bytes(np.random.default_rng(0).bytes(3 * 2**20))
        response = live.upload(big)
        assert response.status_code == 413 and "limit" in response.json()["detail"]
        _stored_nothing(live)


def test_upload_to_missing_project(service: LiveServer, tmp_path: Path) -> None:
    response = service.upload(write_png_zip(FRAMES[:2], tmp_path / "f.zip"), project_id=999)
    assert response.status_code == 404 and "project 999" in response.json()["detail"]
    _stored_nothing(service)


def test_a_lead_deletes_a_video_and_annotated_ones_only_when_asked(
    service: LiveServer, video: dict
) -> None:
    folder = service.settings.media_root / "videos" / str(video["id"])
    assert folder.exists()
    keyframes = [{"t": 0, "x": 5, "y": 5, "kind": "ENTER"}]
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes})
        assert track.status_code == 201
    with service.db.write() as session:  # as if its flow were being computed
        session.execute(update(Video).where(Video.id == video["id"]).values(flow_status="running"))
        session.commit()
    with service.client("lead") as client:
        busy = client.delete(f"/api/videos/{video['id']}")
        assert busy.status_code == 409 and "being processed" in busy.json()["detail"]
        with service.db.write() as session:
            session.execute(
                update(Video).where(Video.id == video["id"]).values(flow_status="failed")
            )
            session.commit()
        kept = client.delete(f"/api/videos/{video['id']}")
        assert kept.status_code == 409 and "1 tracks and 0 objects" in kept.json()["detail"]
        assert client.get(f"/api/tracks/{track.json()['id']}").status_code == 200
        assert folder.exists()

        assert client.delete(f"/api/videos/{video['id']}?discard=true").status_code == 204
        assert client.get(f"/api/videos/{video['id']}").status_code == 404
        assert client.get(f"/api/tracks/{track.json()['id']}").status_code == 404
        assert client.get(f"/api/projects/{service.project_id}/videos").json() == []
        tasks = client.get(f"/api/projects/{service.project_id}/tasks").json()
        assert [t for t in tasks if t["video_id"] == video["id"]] == []
        assert not folder.exists()
        again = client.delete(f"/api/videos/{video['id']}")
        assert again.status_code == 404 and "does not exist" in again.json()["detail"]


def test_a_video_nobody_annotated_is_deleted_at_once(service: LiveServer, video: dict) -> None:
    with service.client("lead") as client:
        assert client.delete(f"/api/videos/{video['id']}").status_code == 204
    _stored_nothing(service)


def test_a_failed_video_is_deleted(service: LiveServer, video: dict) -> None:
    with service.db.write() as session:  # its ingest failed: its flow never left "pending"
        values = {"status": "failed", "flow_status": "pending", "error": "corrupt"}
        session.execute(update(Video).where(Video.id == video["id"]).values(**values))
        session.commit()
    with service.client("lead") as client:
        assert client.delete(f"/api/videos/{video['id']}").status_code == 204
    _stored_nothing(service)


def test_a_save_racing_the_deletion_of_its_video_is_a_404_not_a_500(
    service: LiveServer, tmp_path: Path
) -> None:
    source = write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip")
    keyframes = [{"t": 0, "x": 5, "y": 5, "kind": "ENTER"}]
    for _ in range(4):
        video = service.wait_video(service.upload(source).json()["id"])
        barrier = threading.Barrier(3)

        def save(video_id: int = video["id"], barrier: threading.Barrier = barrier) -> int:
            with service.client("annotator") as client:
                barrier.wait()
                url = f"/api/videos/{video_id}/tracks"
                return client.post(url, json={"keyframes": keyframes}).status_code

        def delete(video_id: int = video["id"], barrier: threading.Barrier = barrier) -> int:
            with service.client("lead") as client:
                barrier.wait()
                return client.delete(f"/api/videos/{video_id}?discard=true").status_code

        with ThreadPoolExecutor(3) as pool:
            saves = [pool.submit(save), pool.submit(save)]
            deleted = pool.submit(delete).result()
            statuses = sorted(f.result() for f in saves)
        assert deleted == 204 and set(statuses) <= {201, 404}, (deleted, statuses)
        with service.client("lead") as client:
            assert client.get(f"/api/videos/{video['id']}/tracks").status_code == 404


def _limited(database_url: str, tmp_path: Path, **limits: float) -> LiveServer:
    settings = Settings.from_env(
        env={}, data_dir=tmp_path / "data", database_url=database_url, argon2_time_cost=1,
        argon2_memory_kib=8192, **limits,
    )  # fmt: skip
    return LiveServer(settings)


def test_frames_over_the_pixel_limit_are_refused_before_decoding(
    database_url: str, tmp_path: Path
) -> None:
    mp4 = write_video(FRAMES, tmp_path / "clip.mp4")
    zipped = write_png_zip(FRAMES, tmp_path / "frames.zip")
    with _limited(database_url, tmp_path, max_frame_megapixels=0.003) as live:  # 64x48 = 3072
        live.seed()
        for path in (mp4, zipped):
            response = live.upload(path)
            assert response.status_code == 413, response.text
            assert "64x48 pixels, over the limit of 0.003 megapixels" in response.json()["detail"]
        _stored_nothing(live)


def test_videos_that_decode_to_more_than_the_limit_are_refused(
    database_url: str, tmp_path: Path
) -> None:
    mp4 = write_video(FRAMES, tmp_path / "clip.mp4")  # the container says 12 frames
    webm = write_video(FRAMES, tmp_path / "clip.webm", codec="libvpx-vp9")  # it does not
    zipped = write_png_zip(FRAMES, tmp_path / "frames.zip")
    limit = 11 * 64 * 48 * 3 / 2**30  # 11 frames' worth
    with _limited(database_url, tmp_path, max_decoded_gib=limit) as live:
        live.seed()
        for path in (mp4, zipped):
            response = live.upload(path)
            assert response.status_code == 413, response.text
            assert "12 frames of 64x48 decode to more than" in response.json()["detail"]
        _stored_nothing(live)
        response = live.upload(webm)
        assert response.status_code == 202, response.text
        video = live.wait_video(response.json()["id"])
        assert video["status"] == "failed" and "12 frames of 64x48" in video["error"], video
        assert not (live.settings.media_root / "videos" / str(video["id"])).exists()


def test_a_lead_cancels_an_ingest_by_deleting_the_video(
    service: LiveServer, tmp_path: Path
) -> None:
    long = write_video(make_frames(300, 240, 320), tmp_path / "long.mp4")
    with service.client("lead") as client:
        for when in ("at once", "while decoding"):
            video = service.upload(long).json()
            if when == "while decoding":
                while client.get(f"/api/videos/{video['id']}").json()["status"] == "queued":
                    time.sleep(0.01)
            deleted = client.delete(f"/api/videos/{video['id']}").status_code
            # queued: gone at once (204), unless a worker took it that instant; decoding: 202
            assert deleted == 202 if when == "while decoding" else deleted in (202, 204)
            deadline = time.monotonic() + 60
            while _jobs_left(service) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not _jobs_left(service), when
            assert client.get(f"/api/videos/{video['id']}").status_code == 404
            _stored_nothing(service)
        # Nothing of the cancelled jobs touches the next upload (which may take their id).
        again = service.wait_video(service.upload(long).json()["id"])
        assert again["status"] == "ready" and again["n_frames"] == 300, again


def _jobs_left(service: LiveServer) -> int:
    with service.db.read() as session:
        return session.scalar(
            select(func.count()).select_from(Job).where(Job.status.in_(["queued", "running"]))
        )


def test_a_damaged_video_that_decodes_part_way_is_ready_with_a_warning(
    service: LiveServer, tmp_path: Path
) -> None:
    frames = make_frames(30, 48, 64)
    data = bytearray(write_video(frames, tmp_path / "ok.avi", codec="mpeg4").read_bytes())
    middle = len(data) // 2
    data[middle : middle + 3000] = bytes(range(256)) * 11 + bytes(184)  # a damaged stretch
    (tmp_path / "damaged.avi").write_bytes(bytes(data))
    video = service.wait_video(service.upload(tmp_path / "damaged.avi").json()["id"])
    assert video["status"] == "ready", video
    assert video["n_frames"] < 30
    assert f"decoded {video['n_frames']} of the 30 frames" in video["warning"], video
    whole = service.wait_video(service.upload(tmp_path / "ok.avi").json()["id"])
    assert whole["n_frames"] == 30 and whole["warning"] is None


def test_a_variable_frame_rate_video_reports_the_rate_of_its_timestamps(
    service: LiveServer, tmp_path: Path
) -> None:
    path = tmp_path / "vfr.mkv"  # the stream says 25 fps; its frames are 0.4 s apart
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for i, frame in enumerate(FRAMES):
            picture = av.VideoFrame.from_ndarray(frame, format="rgb24")
            picture.pts, picture.time_base = i * 400, Fraction(1, 1000)
            for packet in stream.encode(picture):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    video = service.wait_video(service.upload(path).json()["id"])
    assert video["status"] == "ready" and video["n_frames"] == 12, video
    assert video["fps"] == pytest.approx(2.5, rel=0.01) and video["stated_fps"] == 25, video
    steady = service.wait_video(
        service.upload(write_video(FRAMES, tmp_path / "c.mp4")).json()["id"]
    )
    assert steady["fps"] == pytest.approx(25, rel=0.05) and steady["stated_fps"] is None
