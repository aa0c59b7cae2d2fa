"""The API with its media on S3 (SeaweedFS, ``tests/s3.py``; issue 17): an uploaded video's
frames and flow live in the bucket, not in the data folder; frames are served from there
with their immutable caching, the assist follows the flow read from there, and an export
and an import go through the bucket."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from model.tapvid import read_dataset
from scenes.gentle import make_video
from scenes.render import write_video
from server.config import Settings
from tests.live import LiveServer
from tests.media_samples import make_frames, write_png_zip
from tests.s3 import S3Server
from tests.server.api.test_exports_api import EXPORTED, add_tracks, export, import_file, wait_job

N_FRAMES, SIZE = 32, 128
pytestmark = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)  # PostgreSQL
# with S3: tests/server/jobs/test_workers_redis.py


@pytest.fixture
def media_url(s3: S3Server) -> str:
    return s3.media_url()


@pytest.fixture
def settings(settings: Settings, s3: S3Server, media_url: str) -> Settings:
    return dataclasses.replace(settings, media_url=media_url, s3_endpoint_url=s3.endpoint_url)


def _no_media_on_disk(settings: Settings) -> None:
    """The data folder holds no media: only an empty scratch (uploads, working folders)."""
    assert not (settings.data_dir / "media").exists()
    scratch = settings.data_dir / "scratch"
    assert [p for p in scratch.rglob("*") if p.is_file()] == []


def test_frames_and_the_assist_are_served_from_s3(
    s3: S3Server, media_url: str, settings: Settings, tmp_path: Path
) -> None:
    scene = make_video(7, N_FRAMES, SIZE, SIZE, n_objects=2, exiting_objects=0, shake=3.0)
    write_video(scene, tmp_path / "synthetic.mp4")
    with LiveServer(dataclasses.replace(settings, flow_engine="dis")) as service:
        service.seed()
        video_id = service.upload(tmp_path / "synthetic.mp4").json()["id"]
        assert service.wait_video(video_id)["status"] == "ready"
        assert service.wait_video(video_id, field="flow_status")["flow_status"] == "ready"
        keys = s3.keys(media_url, f"videos/{video_id}")
        frames = [k for k in keys if "/frames/" in k]
        assert len(frames) == N_FRAMES and f"videos/{video_id}/source.mp4" in keys
        assert f"videos/{video_id}/flow.zarr/zarr.json" in keys
        _no_media_on_disk(settings)

        truth = scene.sample_tracks(24, np.random.default_rng(1), object_fraction=0, query_frame=0)
        inside = (truth.points > 16) & (truth.points < SIZE - 16)  # away from the borders
        keep = [i for i in range(24) if not truth.occluded[i].any() and inside[i].all()][:3]
        assert len(keep) >= 2, "the synthetic scene hides too many background points"
        errors: dict[str, list[float]] = {"assist": [], "still": []}
        with service.client("annotator") as client:
            frame = client.get(f"/api/videos/{video_id}/frames/5")
            assert frame.status_code == 200 and frame.headers["content-type"] == "image/jpeg"
            assert frame.content == s3.get(media_url, f"videos/{video_id}/frames/000005.jpg")
            assert "immutable" in frame.headers["cache-control"]
            again = client.get(
                f"/api/videos/{video_id}/frames/5",
                headers={"If-None-Match": frame.headers["etag"]},
            )
            assert again.status_code == 304
            assert client.get(f"/api/videos/{video_id}/frames/{N_FRAMES}").status_code == 404

            for i in keep:  # one click, left open: the flow carries the point on (no solve)
                points = truth.points[i]
                keyframes = [
                    {"t": 0, "x": float(points[0, 0]), "y": float(points[0, 1]), "kind": "ENTER"}
                ]
                response = client.post(
                    f"/api/videos/{video_id}/interpolate", json={"keyframes": keyframes}
                )
                assert response.status_code == 200, response.text
                got = response.json()
                assert (got["method"], got["note"]) == ("assist", None)
                assert None not in got["points"]
                dense = np.array(got["points"], dtype=np.float64)
                errors["assist"].append(float(np.linalg.norm(dense - points, axis=1).mean()))
                errors["still"].append(float(np.linalg.norm(points[0] - points, axis=1).mean()))
            track = client.post(f"/api/videos/{video_id}/tracks", json={"keyframes": keyframes})
            assert track.status_code == 201, track.text
            hints = client.get(f"/api/tracks/{track.json()['id']}/hints")
            assert hints.status_code == 200 and hints.json()["note"] is None
            assert max(hints.json()["doubt"][1:]) > 0  # the flow's own doubt, read from S3
    mean = {mode: float(np.mean(e)) for mode, e in errors.items()}
    assert mean["assist"] < 0.5 * mean["still"], mean  # the flow from S3 was followed


def test_an_export_and_its_import_go_through_s3(
    s3: S3Server, media_url: str, settings: Settings, tmp_path: Path
) -> None:
    with LiveServer(dataclasses.replace(settings, flow_engine="off")) as service:
        service.seed()
        source = write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip")
        video = service.wait_video(service.upload(source).json()["id"])
        assert video["status"] == "ready", video
        add_tracks(service, video["id"])
        fmt = "tapvid-davis"
        first, path = export(
            service, tmp_path, format=fmt, resolution="native", tracks="all", videos=[video["id"]]
        )
        assert s3.keys(media_url, f"exports/{first['id']}") == [
            f"exports/{first['id']}/{first['filename']}"
        ]
        assert first["summary"]["bytes"] == path.stat().st_size  # streamed whole from S3
        [(_, frames, points, occluded)] = read_dataset(path, fmt)

        response = import_file(service, path, fmt)
        assert response.status_code == 202, response.text
        imported = wait_job(service, f"/api/imports/{response.json()['id']}")
        assert imported["status"] == "done", imported
        assert imported["summary"]["tracks"] == EXPORTED
        assert s3.keys(media_url, "imports") == []  # the uploaded dataset went once stored
        [video_id] = imported["summary"]["videos"]
        assert len(s3.keys(media_url, f"videos/{video_id}/frames")) == 20  # lossless: .png

        _, path_again = export(
            service, tmp_path, format=fmt, resolution="native", tracks="all", videos=[video_id]
        )
        [(_, frames2, points2, occluded2)] = read_dataset(path_again, fmt)
        np.testing.assert_array_equal(frames2, frames)
        np.testing.assert_array_equal(points2, points)
        np.testing.assert_array_equal(occluded2, occluded)
        _no_media_on_disk(settings)
