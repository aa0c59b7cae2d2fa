"""TAP-Vid exports over HTTP: the three formats at native and 256x256, exported, imported
again and exported again, the job's status and download (with the token, or by a link),
the list, deletion and retention of export files, and the errors of bad requests."""

from __future__ import annotations

import dataclasses
import io
import time
import zipfile
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import update

from model.tapvid import fill_occluded, read_dataset
from server.config import Settings
from server.datasets.export import write_export
from server.db.models import ApiToken, Export, Job
from tests.live import LiveServer
from tests.media_samples import decode_jpeg, make_frames, write_png_zip

# Tracks on the 20-frame 64x48 video: always visible (corner to corner), with gaps and a
# one-frame segment, and open at the end; and one never visible, which no export holds.
TRACKS: list[list[dict[str, Any]]] = [
    [
        {"t": 0, "x": 0, "y": 0, "kind": "ENTER"},
        {"t": 10, "x": 30.5, "y": 20.25, "kind": "MOVE"},
        {"t": 19, "x": 64, "y": 48, "kind": "EXIT"},
    ],
    [
        {"t": 2, "x": 10, "y": 10, "kind": "ENTER"},
        {"t": 5, "x": 12.3, "y": 11.7, "kind": "EXIT"},
        {"t": 9, "x": 40, "y": 30, "kind": "ENTER"},
        {"t": 9, "x": 40, "y": 30, "kind": "EXIT"},
        {"t": 14, "x": 5.5, "y": 40.1, "kind": "ENTER"},
    ],
    [],
]
EXPORTED = 2  # TRACKS but the never-visible one


def add_tracks(service: LiveServer, video_id: int) -> list[dict[str, Any]]:
    with service.client("annotator") as client:
        created = [
            client.post(f"/api/videos/{video_id}/tracks", json={"keyframes": kfs}) for kfs in TRACKS
        ]
    assert all(r.status_code == 201 for r in created), [r.text for r in created]
    return [r.json() for r in created]


def wait_job(service: LiveServer, url: str, timeout: float = 60) -> dict[str, Any]:
    """Poll an export or import until it is ``done`` or ``failed``."""
    deadline = time.monotonic() + timeout
    with service.client("lead") as client:
        while True:
            state = client.get(url).json()
            if state["status"] in ("done", "failed") or time.monotonic() > deadline:
                return state
            time.sleep(0.05)


def export(service: LiveServer, tmp_path: Path, **body: Any) -> tuple[dict[str, Any], Path]:
    """Export through the API; return the finished export and the dataset's path (a pickle,
    or the folder of kinetics shards unpacked from the download)."""
    with service.client("lead") as client:
        response = client.post(f"/api/projects/{service.project_id}/exports", json=body)
        assert response.status_code == 202, response.text
        assert response.json()["status"] == "queued"
        done = wait_job(service, f"/api/exports/{response.json()['id']}")
        assert done["status"] == "done", done
        assert done["progress"] == 1.0 and done["error"] is None
        download = client.get(done["download"])
    assert download.status_code == 200, download.text
    name = f"export-{done['id']}"
    if body["format"] != "tapvid-kinetics":
        path = tmp_path / f"{name}.pkl"
        path.write_bytes(download.content)
        return done, path
    assert download.headers["content-type"] == "application/zip"
    with zipfile.ZipFile(io.BytesIO(download.content)) as archive:
        names = archive.namelist()
        archive.extractall(tmp_path / name)
    folders = {Path(n).parent for n in names}
    assert len(folders) == 1, names
    return done, tmp_path / name / folders.pop()


def import_file(service: LiveServer, path: Path, fmt: str, role: str = "lead") -> Any:
    """POST an import; ``path`` is a pickle, or a folder of kinetics shards (zipped here)."""
    if path.is_dir():
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as archive:
            for shard in sorted(path.iterdir()):
                archive.write(shard, f"shards/{shard.name}")
        content, name = buffer.getvalue(), "shards.zip"
    else:
        content, name = path.read_bytes(), path.name
    with service.client(role) as client:
        return client.post(
            f"/api/projects/{service.project_id}/imports",
            files={"file": (name, content, "application/octet-stream")},
            data={"format": fmt},
        )


def expected_tracks(tracks: list[dict[str, Any]], width: int, height: int):
    points = np.array(
        [[p if p is not None else (np.nan, np.nan) for p in t["points"]] for t in tracks]
    )
    occluded = np.array([t["occluded"] for t in tracks])
    return fill_occluded(points / (width, height), occluded).astype(np.float32), occluded


def stored_frames(service: LiveServer, video: dict[str, Any]) -> np.ndarray:
    with service.client("lead") as client:
        return np.stack(
            [
                decode_jpeg(client.get(f"/api/videos/{video['id']}/frames/{t}").content)
                for t in range(video["n_frames"])
            ]
        )


@pytest.mark.parametrize("fmt", ["tapvid-davis", "tapvid-kinetics", "tapvid-rgb-stacking"])
def test_export_import_export_round_trip(
    service: LiveServer, video: dict, tmp_path: Path, fmt: str
) -> None:
    tracks = add_tracks(service, video["id"])
    frames = stored_frames(service, video)
    points, occluded = expected_tracks(tracks[:EXPORTED], video["width"], video["height"])
    jpeg = fmt == "tapvid-kinetics"  # frames are JPEG in the format: a small error remains

    for resolution in ("native", 256):
        first, path = export(
            service, tmp_path, format=fmt, resolution=resolution, tracks="all", videos=[video["id"]]
        )
        assert first["summary"]["videos"] == 1 and first["summary"]["tracks"] == EXPORTED
        [(name, got_frames, got_points, got_occluded)] = read_dataset(path, fmt)
        assert name == video["name"]
        np.testing.assert_array_equal(got_points, points)
        np.testing.assert_array_equal(got_occluded, occluded)
        if resolution == "native":
            assert got_frames.shape == frames.shape
            if jpeg:
                assert np.abs(got_frames.astype(int) - frames).mean() < 2
            else:
                np.testing.assert_array_equal(got_frames, frames)
        else:
            assert got_frames.shape == (20, 256, 256, 3)

        response = import_file(service, path, fmt)
        assert response.status_code == 202, response.text
        imported = wait_job(service, f"/api/imports/{response.json()['id']}")
        assert imported["status"] == "done", imported
        [video_id] = imported["summary"]["videos"]
        assert imported["summary"]["tracks"] == EXPORTED

        again, path_again = export(
            service, tmp_path, format=fmt, resolution=resolution, tracks="all", videos=[video_id]
        )
        [(name2, frames2, points2, occluded2)] = read_dataset(path_again, fmt)
        assert name2 == name
        np.testing.assert_array_equal(points2, got_points)
        np.testing.assert_array_equal(occluded2, got_occluded)
        if jpeg:
            assert np.abs(frames2.astype(int) - got_frames).mean() < 2
        else:
            np.testing.assert_array_equal(frames2, got_frames)


def test_imported_tracks_are_marked_and_kept_as_given(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    tracks = add_tracks(service, video["id"])
    _, path = export(service, tmp_path, format="tapvid-davis", resolution="native", tracks="all")
    response = import_file(service, path, "tapvid-davis")
    imported = wait_job(service, f"/api/imports/{response.json()['id']}")
    [video_id] = imported["summary"]["videos"]
    with service.client("annotator") as client:
        new_video = client.get(f"/api/videos/{video_id}").json()
        new_tracks = client.get(f"/api/videos/{video_id}/tracks").json()
        frame = client.get(f"/api/videos/{video_id}/frames/0")
    assert (new_video["status"], new_video["n_frames"], new_video["width"]) == ("ready", 20, 64)
    assert new_video["provenance"] == {
        "import_id": imported["id"],
        "format": "tapvid-davis",
        "source": path.name,
        "video": video["name"],
    }
    assert frame.headers["content-type"] == "image/png"
    for index, (old, new) in enumerate(zip(tracks[:EXPORTED], new_tracks, strict=True)):
        assert new["interpolation"] == "imported" and new["note"] is None
        assert new["state"] == "accepted"
        assert new["provenance"]["track"] == index
        assert new["occluded"] == old["occluded"]
        for p, q in zip(old["points"], new["points"], strict=True):
            assert q == (None if p is None else pytest.approx(p, abs=1e-4))
        visible = sum(not o for o in new["occluded"])
        one_frame_segments = 1 if index == 1 else 0
        assert len(new["keyframes"]) == visible + one_frame_segments

    # An edit keeps the track imported: keyframes are filled linearly, never from the flow.
    edited = new_tracks[0]
    keyframes = [edited["keyframes"][0], edited["keyframes"][-1]]
    with service.client("reviewer") as client:
        response = client.put(
            f"/api/tracks/{edited['id']}",
            json={"base_revision": edited["revision"], "keyframes": keyframes},
        )
    assert response.status_code == 200, response.text
    assert response.json()["interpolation"] == "imported" and response.json()["note"] is None


def test_accepted_tracks_only_by_default_and_an_empty_export_says_why(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    add_tracks(service, video["id"])  # drafts
    done, path = export(service, tmp_path, format="tapvid-davis")
    assert done["tracks"] == "accepted" and done["resolution"] == 256
    assert done["summary"]["videos"] == 0
    assert "no video has accepted tracks" in done["summary"]["note"]
    assert done["summary"]["skipped"] == [
        {"video_id": video["id"], "name": video["name"], "reason": "no accepted tracks"}
    ]
    assert list(read_dataset(path, "tapvid-davis")) == []


def test_bad_export_requests_and_downloads(service: LiveServer, video: dict) -> None:
    url = f"/api/projects/{service.project_id}/exports"
    with service.client("lead") as client:
        for body, status, message in [
            ({"format": "tapvid-youtube"}, 422, "format"),
            ({"format": "tapvid-davis", "resolution": 128}, 422, "resolution"),
            ({"format": "tapvid-davis", "tracks": "some"}, 422, "tracks"),
            ({"format": "tapvid-davis", "videos": [video["id"], 999]}, 422, "999 are not videos"),
            ({"format": "tapvid-kinetics", "shards": 0}, 422, "shards"),
            ({"format": "tapvid-davis", "videos": []}, 422, "videos"),
        ]:
            response = client.post(url, json=body)
            assert response.status_code == status, (body, response.text)
            assert message in response.json()["detail"], response.json()
        assert client.post("/api/projects/999/exports", json={"format": "tapvid-davis"}).json()[
            "detail"
        ] == ("project 999 does not exist")
        assert client.get("/api/exports/999").status_code == 404
        assert client.get("/api/exports/999/download").status_code == 404


def test_only_the_newest_exports_keep_their_files(settings: Settings, tmp_path: Path) -> None:
    with LiveServer(dataclasses.replace(settings, exports_keep=2)) as service:
        service.seed()
        upload = service.upload(write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip"))
        assert service.wait_video(upload.json()["id"])["status"] == "ready"
        add_tracks(service, upload.json()["id"])
        made = [export(service, tmp_path, format="tapvid-davis", tracks="all")[0] for _ in range(3)]
        folders = [service.settings.media_root / "exports" / str(e["id"]) for e in made]
        with service.client("lead") as client:
            listed = client.get(f"/api/projects/{service.project_id}/exports").json()
            assert [e["id"] for e in listed] == [e["id"] for e in reversed(made)]
            oldest = listed[-1]
            assert oldest["removed_at"] is not None and oldest["download"] is None
            assert oldest["status"] == "done" and oldest["summary"]["tracks"] == EXPORTED
            gone = client.get(f"/api/exports/{oldest['id']}/download")
            assert gone.status_code == 410
            assert "TAPVID_EXPORTS_KEEP" in gone.json()["detail"]
            assert not folders[0].exists()
            for kept, folder in zip(listed[:2], reversed(folders[1:]), strict=True):
                assert kept["removed_at"] is None
                body = client.get(kept["download"]).content
                assert (
                    len(body)
                    == kept["summary"]["bytes"]
                    == (folder / "project-1-tapvid-davis-256.pkl").stat().st_size
                )


def test_a_lead_deletes_an_export_once_its_job_is_over(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    done, _ = export(service, tmp_path, format="tapvid-davis", tracks="all")
    folder = service.settings.media_root / "exports" / str(done["id"])
    assert folder.exists()
    with service.db.write() as session:  # as if its job were still writing the file
        job_id = session.get(Export, done["id"]).job_id
        session.execute(update(Job).where(Job.id == job_id).values(status="running"))
        session.commit()
    with service.client("lead") as client:
        busy = client.delete(f"/api/exports/{done['id']}")
        assert busy.status_code == 409 and "is running" in busy.json()["detail"]
        assert folder.exists()
        with service.db.write() as session:
            session.execute(update(Job).where(Job.id == job_id).values(status="done"))
            session.commit()
        assert client.delete(f"/api/exports/{done['id']}").status_code == 204
        assert not folder.exists()
        assert client.get(f"/api/exports/{done['id']}").status_code == 404
        assert client.get(f"/api/projects/{service.project_id}/exports").json() == []
        again = client.delete(f"/api/exports/{done['id']}")
        assert again.status_code == 404 and "does not exist" in again.json()["detail"]
        assert client.get("/api/projects/999/exports").status_code == 404


def test_a_video_deleted_before_its_export_runs_is_listed_as_skipped(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    add_tracks(service, video["id"])
    summary = write_export(
        service.db,
        service.app.state.tapvid.media,
        project_id=service.project_id,
        fmt="tapvid-davis",
        resolution=256,
        tracks="all",
        video_ids=[video["id"], 999],  # 999: deleted after the export was queued
        shards=1,
        output=tmp_path / "out.pkl",
    )
    assert (summary["videos"], summary["tracks"]) == (1, EXPORTED)
    assert summary["skipped"] == [{"video_id": 999, "name": None, "reason": "deleted"}]


def test_a_download_link_works_without_the_header_for_that_export_only(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    add_tracks(service, video["id"])
    first, path = export(service, tmp_path, format="tapvid-davis", tracks="all")
    second, _ = export(service, tmp_path, format="tapvid-rgb-stacking", tracks="all")
    with service.client("lead") as client:
        link = client.post(f"/api/exports/{first['id']}/link")
        assert link.status_code == 200, link.text
        url = link.json()["url"]
        key = url.split("key=")[1]
        assert client.post("/api/exports/999/link").status_code == 404
    with service.client() as anonymous:
        download = anonymous.get(url)
        assert download.status_code == 200 and download.content == path.read_bytes()
        assert "attachment" in download.headers["content-disposition"]
        other = anonymous.get(f"/api/exports/{second['id']}/download?key={key}")
        assert other.status_code == 401
        assert f"not one for export {second['id']}" in other.json()["detail"]
        as_bearer = anonymous.get("/api/me", headers={"Authorization": f"Bearer {key}"})
        assert as_bearer.status_code == 401  # a key is never a login token
        assert anonymous.get(f"/api/exports/{first['id']}/download").status_code == 401
    with service.db.write() as session:  # a minute later
        session.execute(
            update(ApiToken)
            .where(ApiToken.scope.is_not(None))
            .values(expires_at=datetime.now(UTC) - timedelta(seconds=1))
        )
        session.commit()
    with service.client() as anonymous:
        expired = anonymous.get(url)
        assert expired.status_code == 401 and "expired" in expired.json()["detail"]
