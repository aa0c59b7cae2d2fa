"""Importing TAP-Vid datasets over HTTP: every kind of bad pickle is refused with a message
naming the problem and stores nothing; uploads from non-leads are never unpickled."""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from server.config import Settings
from tests.live import LiveServer
from tests.server.api.test_exports_api import wait_job


def _record(**changes: Any) -> dict[str, Any]:
    """A valid DAVIS record (4 frames of 8x8, 2 tracks) with ``changes`` applied
    (a value of None removes the key)."""
    record = {
        "video": np.full((4, 8, 8, 3), 90, np.uint8),
        "points": np.full((2, 4, 2), 0.5, np.float32),
        "occluded": np.zeros((2, 4), bool),
    }
    record.update(changes)
    return {k: v for k, v in record.items() if v is not None}


def _pickle(data: Any) -> bytes:
    return pickle.dumps(data, protocol=4)


def _kinetics_zip(shards: list[list[dict[str, Any]]]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for i, shard in enumerate(shards):
            archive.writestr(f"ds/{i:04d}_of_{len(shards):04d}.pkl", _pickle(shard))
    return buffer.getvalue()


def _jpeg_record(video_id: str, **changes: Any) -> dict[str, Any]:
    record = _record()
    jpegs = [cv2.imencode(".jpg", frame)[1].tobytes() for frame in record["video"]]
    record["video"] = np.array(jpegs, dtype=object)
    record.update(video_id=video_id, **changes)
    return record


GOOD = _pickle({"ok": _record()})
BAD_POINTS = np.full((2, 4, 2), 0.5, np.float32)
BAD_POINTS[1, 2] = np.nan
FAR_POINTS = np.full((2, 4, 2), 0.5, np.float32)
FAR_POINTS[0, 3] = (1.2, 0.5)

BAD_DATASETS: list[tuple[str, str, bytes, str]] = [
    ("tapvid-davis", "bad.pkl", _pickle({"v": _record(occluded=None)}), "missing keys"),
    ("tapvid-davis", "bad.pkl", _pickle({"v": _record(extra=1)}), "unexpected keys ['extra']"),
    (
        "tapvid-davis",
        "bad.pkl",
        _pickle({"v": _record(points=np.zeros((2, 3, 2), np.float32))}),
        "'points' has shape (2, 3, 2)",
    ),
    (
        "tapvid-davis",
        "bad.pkl",
        _pickle({"v": _record(points=np.zeros((2, 4, 2), np.int64))}),
        "'points' must be a float32",
    ),
    (
        "tapvid-davis",
        "bad.pkl",
        _pickle({"v": _record(occluded=np.zeros((2, 4), np.uint8))}),
        "'occluded' must be a bool array",
    ),
    (
        "tapvid-davis",
        "bad.pkl",
        _pickle({"v": _record(video=np.zeros((4, 8, 8, 3), np.float32))}),
        "'video' must be a uint8 array",
    ),
    ("tapvid-davis", "bad.pkl", _pickle({"v": _record(points=BAD_POINTS)}), "non-finite"),
    ("tapvid-davis", "bad.pkl", _pickle({"v": _record(points=FAR_POINTS)}), "outside the image"),
    ("tapvid-davis", "bad.pkl", GOOD[: len(GOOD) // 2], "cannot unpickle"),
    ("tapvid-davis", "bad.pkl", b"not a pickle at all", "cannot unpickle"),
    ("tapvid-davis", "bad.pkl", _pickle([_record()]), "top level is a list"),
    ("tapvid-rgb-stacking", "bad.pkl", _pickle({"v": _record()}), "top level is a dict"),
    (
        "tapvid-kinetics",
        "bad.zip",
        _kinetics_zip([[_jpeg_record("a")], [_jpeg_record("b", video=np.array([b"x"], object))]]),
        "frame 0 is not a decodable JPEG",
    ),
    (
        "tapvid-kinetics",
        "bad.zip",
        _kinetics_zip([[_jpeg_record("a")], [_record()]]),
        "missing keys ['video_id']",
    ),
    ("tapvid-kinetics", "bad.zip", _kinetics_zip([]), "no shard files"),
]


def _post(service: LiveServer, fmt: str, name: str, content: bytes, role: str = "lead") -> Any:
    with service.client(role) as client:
        return client.post(
            f"/api/projects/{service.project_id}/imports",
            files={"file": (name, content, "application/octet-stream")},
            data={"format": fmt},
        )


def _stored_nothing(service: LiveServer) -> None:
    media = service.settings.media_root
    assert list((media / "uploads").iterdir()) == []
    assert list((media / "videos").iterdir()) == []
    assert not (media / "imports").exists() or list((media / "imports").iterdir()) == []
    with service.client("lead") as client:
        assert client.get(f"/api/projects/{service.project_id}/videos").json() == []


def test_bad_datasets_are_refused_naming_the_problem(service: LiveServer) -> None:
    for fmt, name, content, message in BAD_DATASETS:
        response = _post(service, fmt, name, content)
        assert response.status_code == 202, response.text
        result = wait_job(service, f"/api/imports/{response.json()['id']}")
        assert result["status"] == "failed", (message, result)
        assert message in result["error"] and result["error"].startswith(name), result["error"]
        assert str(service.settings.media_root) not in result["error"]
        assert result["summary"] is None
        _stored_nothing(service)

    # The wrong kind of file for the format is refused at once.
    for fmt, name, content, message in [
        ("tapvid-davis", "shards.zip", _kinetics_zip([[_jpeg_record("a")]]), "one pickle file"),
        ("tapvid-kinetics", "one.pkl", GOOD, "upload a zip"),
        ("tapvid-youtube", "one.pkl", GOOD, "format"),
    ]:
        response = _post(service, fmt, name, content)
        assert response.status_code == 422 and message in response.json()["detail"], response.text
    _stored_nothing(service)

    response = _post(service, "tapvid-davis", "good.pkl", GOOD)
    result = wait_job(service, f"/api/imports/{response.json()['id']}")
    assert result["status"] == "done" and result["summary"]["tracks"] == 2, result


def test_uploads_of_non_leads_are_never_unpickled(service: LiveServer, tmp_path: Path) -> None:
    marker = tmp_path / "unpickled"

    class Evil:
        def __reduce__(self) -> tuple[Any, ...]:
            return (open, (str(marker), "w"))

    for role in ("annotator", "reviewer"):
        response = _post(service, "tapvid-davis", "evil.pkl", pickle.dumps({"v": Evil()}), role)
        assert response.status_code == 403 and "needs the lead role" in response.json()["detail"]
    with service.client() as client:
        assert client.get("/api/imports/1").status_code == 401
    assert not marker.exists()
    _stored_nothing(service)


def test_a_pickle_that_would_run_code_runs_nothing_and_stores_nothing(
    service: LiveServer, tmp_path: Path
) -> None:
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self) -> tuple[Any, ...]:
            return (os.system, (f"touch {marker}",))

    for fmt, dataset in [
        ("tapvid-davis", {"v": _record(video=Evil())}),
        ("tapvid-rgb-stacking", [_record(), Evil()]),
    ]:
        for protocol in (2, 4, 5):
            response = _post(service, fmt, "evil.pkl", pickle.dumps(dataset, protocol=protocol))
            assert response.status_code == 422, response.text
            assert "posix.system" in response.json()["detail"], response.text
            _stored_nothing(service)

    # Kinetics shards arrive zipped: the job refuses the shard as it reads it.
    evil_zip = _kinetics_zip([[_jpeg_record("a")], [Evil()]])
    response = _post(service, "tapvid-kinetics", "evil.zip", evil_zip)
    assert response.status_code == 202, response.text
    result = wait_job(service, f"/api/imports/{response.json()['id']}")
    assert result["status"] == "failed" and "posix.system" in result["error"], result
    assert str(service.settings.media_root) not in result["error"]
    _stored_nothing(service)
    assert not marker.exists()


def test_an_import_is_bounded_however_its_pickle_shares_arrays(
    database_url: str, tmp_path: Path
) -> None:
    shared = _record(video=np.full((4, 8, 8, 3), 7, np.uint8))
    copies = pickle.dumps({f"copy {i}": shared for i in range(60)}, protocol=4)  # 60 x one array
    assert len(copies) < 3 * len(pickle.dumps({"one": shared}, protocol=4))
    big = _pickle({"big": _record(video=np.zeros((4, 16, 16, 3), np.uint8))})
    settings = Settings.from_env(
        env={}, data_dir=tmp_path / "data", database_url=database_url, argon2_time_cost=1,
        argon2_memory_kib=8192, max_import_videos=50, max_frame_megapixels=0.0001,
        max_decoded_gib=40 * shared["video"].nbytes / 2**30,
    )  # fmt: skip
    with LiveServer(settings) as live:
        live.seed()
        for content, message in [
            (copies, "60 videos; an import takes at most 50"),
            (pickle.dumps({f"copy {i}": shared for i in range(45)}), "more than an import may"),
            (big, "16x16 pixels, over the limit"),
        ]:
            response = _post(live, "tapvid-davis", "copies.pkl", content)
            assert response.status_code == 202, response.text
            result = wait_job(live, f"/api/imports/{response.json()['id']}")
            assert result["status"] == "failed" and message in result["error"], result
            _stored_nothing(live)
