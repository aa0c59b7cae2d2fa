"""``backup`` and ``restore``: a backup taken while the real server keeps saving restores to
a server that serves every saved revision and frame; and the refusals (a non-empty output or
data directory, a folder that is not a backup, a backup of a newer format)."""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import sqlite3
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from alembic import command
from alembic.config import Config
from sqlalchemy import delete, text

from server.backup import FORMAT_VERSION, MANIFEST, _changed_meanwhile, _migrations, _references
from server.cli.main import main
from server.db.engine import MIGRATIONS, Database
from server.db.models import Video
from tests.conftest import _postgres_database
from tests.media_samples import make_frames, write_video
from tests.server.cli_server import (
    CLI,
    add_lead_and_project,
    cli_env,
    free_port,
    lead_headers,
    start_server,
)


def _keyframes(i: int) -> list[dict[str, Any]]:
    return [
        {"t": 1, "x": 5 + i % 40, "y": 6, "kind": "ENTER"},
        {"t": 8, "x": 20, "y": 10 + i % 30, "kind": "EXIT"},
    ]


def _wait_ready(client: httpx.Client, video_id: int) -> dict[str, Any]:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        video = client.get(f"/api/videos/{video_id}").json()
        if video["status"] == "failed" or video["flow_status"] in ("ready", "failed"):
            break
        time.sleep(0.05)
    assert (video["status"], video["flow_status"]) == ("ready", "ready"), video
    return video


class _Saver(threading.Thread):
    """Saves edits of ``tracks`` round-robin until stopped; ``acked[track][revision]`` holds
    the keyframes of every save the server acknowledged."""

    def __init__(self, url: str, headers: dict[str, str], tracks: dict[int, int]) -> None:
        super().__init__(daemon=True)
        self.client = httpx.Client(base_url=url, headers=headers, timeout=60)
        self.revisions = dict(tracks)  # track -> its newest acknowledged revision
        self.acked: dict[int, dict[int, list[dict[str, Any]]]] = {t: {} for t in tracks}
        self.failures: list[str] = []
        self.saves = 0
        self.stop = threading.Event()
        self.lock = threading.Lock()

    def run(self) -> None:
        i = 0
        while not self.stop.is_set():
            for track_id, base in list(self.revisions.items()):
                i += 1
                body = {"base_revision": base, "keyframes": _keyframes(i)}
                response = self.client.put(f"/api/tracks/{track_id}", json=body)
                if response.status_code != 200:
                    self.failures.append(f"{response.status_code} {response.text}")
                    continue
                revision = response.json()["revision"]
                with self.lock:
                    self.acked[track_id][revision] = body["keyframes"]
                    self.revisions[track_id] = revision
                    self.saves += 1

    def newest(self) -> dict[int, int]:
        with self.lock:
            return dict(self.revisions)


def _stop(server: subprocess.Popen) -> None:
    if server.poll() is None:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            server.kill()


@pytest.fixture
def restore_url(database_url: str, tmp_path: Path) -> Any:
    """A second, empty database of the same kind, for the restore."""
    if database_url.startswith("sqlite"):
        yield f"sqlite:///{tmp_path / 'restored' / 'tapvid.sqlite3'}"
        return
    if shutil.which("pg_dump") is None or shutil.which("pg_restore") is None:
        pytest.skip("pg_dump and pg_restore are not on PATH")
    with contextlib.contextmanager(_postgres_database)() as url:
        yield url


def test_backup_while_saving_restores_every_acknowledged_revision(
    database_url: str, restore_url: str, tmp_path: Path
) -> None:
    data_dir, backup_dir, restored_dir = (
        tmp_path / "data",
        tmp_path / "backup",
        tmp_path / "restored",
    )
    env = cli_env(database_url)
    add_lead_and_project(env, data_dir)
    clip = write_video(make_frames(12, 48, 64), tmp_path / "clip.mp4")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    server = start_server(
        [*CLI, "serve", "--data-dir", str(data_dir), "--port", str(port)], env, port
    )
    try:
        headers = lead_headers(url)
        with httpx.Client(base_url=url, headers=headers, timeout=60) as client:
            with clip.open("rb") as handle:
                response = client.post(
                    "/api/projects/1/videos", files={"file": ("clip.mp4", handle)}
                )
            assert response.status_code == 202, response.text
            video = _wait_ready(client, response.json()["id"])
            frames = [
                client.get(f"/api/videos/{video['id']}/frames/{t}").content
                for t in range(video["n_frames"])
            ]
            tracks, firsts = {}, {}
            for i in range(3):
                created = client.post(
                    f"/api/videos/{video['id']}/tracks", json={"keyframes": _keyframes(i)}
                )
                assert created.status_code == 201, created.text
                tracks[created.json()["id"]] = 1
                firsts[created.json()["id"]] = created.json()["keyframes"]
        saver = _Saver(url, headers, tracks)
        saver.start()
        try:
            while saver.saves < 6 and saver.is_alive():  # saving is under way
                time.sleep(0.01)
            before = saver.newest()  # acknowledged before the backup started
            result = subprocess.run(
                [*CLI, "backup", "--output", str(backup_dir), "--data-dir", str(data_dir)],
                env=env,
                capture_output=True,
                text=True,
            )
            saves_at_end = saver.saves
            while saver.saves < saves_at_end + 3 and saver.is_alive():  # and goes on after
                time.sleep(0.01)
        finally:
            saver.stop.set()
            saver.join(60)
        assert result.returncode == 0, result.stderr
        assert "backed up 1 videos and 3 tracks" in result.stdout
        assert saver.failures == []
    finally:
        _stop(server)

    manifest = json.loads((backup_dir / MANIFEST).read_text())
    assert manifest["format_version"] == FORMAT_VERSION
    assert manifest["alembic_revision"] == _migrations()[0]
    assert manifest["counts"]["videos"] == 1 and manifest["counts"]["tracks"] == 3
    assert manifest["warnings"] == []
    assert not (backup_dir / "media" / "uploads").exists()

    restored_env = cli_env(restore_url)
    result = subprocess.run(
        [*CLI, "restore", str(backup_dir), "--data-dir", str(restored_dir)],
        env=restored_env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "restored 1 videos and 3 tracks" in result.stdout and result.stderr == ""
    if restore_url.startswith("sqlite"):
        with contextlib.closing(sqlite3.connect(restored_dir / "tapvid.sqlite3")) as check:
            assert check.execute("PRAGMA integrity_check").fetchall() == [("ok",)]

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    server = start_server(
        [*CLI, "serve", "--data-dir", str(restored_dir), "--port", str(port)], restored_env, port
    )
    try:
        with httpx.Client(base_url=url, headers=lead_headers(url), timeout=60) as client:
            for track_id in tracks:
                track = client.get(f"/api/tracks/{track_id}").json()
                revision = track["revision"]
                assert revision >= before[track_id], "a save acknowledged before is missing"
                assert revision == 1 or revision in saver.acked[track_id]
                revisions = client.get(f"/api/tracks/{track_id}/revisions").json()
                assert [r["revision"] for r in revisions] == list(range(1, revision + 1))
                assert revisions[0]["keyframes"] == firsts[track_id]
                for saved in revisions[1:]:  # each as it was acknowledged
                    assert saved["keyframes"] == saver.acked[track_id][saved["revision"]]
                assert track["keyframes"] == revisions[-1]["keyframes"]
            restored = client.get(f"/api/videos/{video['id']}").json()
            assert (restored["status"], restored["flow_status"]) == ("ready", "ready")
            for t, content in enumerate(frames):
                response = client.get(f"/api/videos/{video['id']}/frames/{t}")
                assert response.status_code == 200 and response.content == content
            edit = client.put(  # and the restored server saves
                f"/api/tracks/{track_id}",
                json={"base_revision": revision, "keyframes": _keyframes(99)},
            )
            assert edit.status_code == 200 and edit.json()["revision"] == revision + 1
    finally:
        _stop(server)


def _sqlite_data(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str) -> list[str]:
    monkeypatch.delenv("TAPVID_DATABASE_URL", raising=False)
    monkeypatch.delenv("TAPVID_MEDIA_DIR", raising=False)
    return ["--data-dir", str(tmp_path / name)]


def test_refusals_leave_everything_as_it_was(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _sqlite_data(tmp_path, monkeypatch, "data")
    output = tmp_path / "out"
    assert main(["backup", "--output", str(output), *data]) == 2
    assert "no database at" in capsys.readouterr().err and not output.exists()

    assert main(["project", "create", "P", *data]) == 0
    output.mkdir()
    (output / "notes.txt").write_text("mine")
    assert main(["backup", "--output", str(output), *data]) == 2
    assert f"{output} is not empty" in capsys.readouterr().err
    assert [p.name for p in output.iterdir()] == ["notes.txt"]
    assert main(["backup", "--output", str(output / "notes.txt"), *data]) == 2
    assert "is not a folder" in capsys.readouterr().err
    inside = tmp_path / "data" / "media" / "b"
    assert main(["backup", "--output", str(inside), *data]) == 2
    assert "inside the media store" in capsys.readouterr().err and not inside.exists()

    target = _sqlite_data(tmp_path, monkeypatch, "target")
    assert main(["restore", str(output), *target]) == 2  # no manifest
    assert "is not a tapvid-annotator backup (it has no manifest.json" in capsys.readouterr().err
    assert main(["restore", str(tmp_path / "missing"), *target]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert not (tmp_path / "target").exists()

    backup = tmp_path / "backup"
    assert main(["backup", "--output", str(backup), *data]) == 0
    assert "backed up 0 videos" in capsys.readouterr().out
    manifest = json.loads((backup / MANIFEST).read_text())
    (tmp_path / "target").mkdir()
    (tmp_path / "target" / "keep.txt").write_text("mine")
    assert main(["restore", str(backup), *target]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "target").iterdir()] == ["keep.txt"]

    fresh = _sqlite_data(tmp_path, monkeypatch, "fresh")
    for change, message in (
        ({"format_version": FORMAT_VERSION + 1}, f"this version reads format {FORMAT_VERSION}"),
        ({"alembic_revision": "9999_future"}, "which this version does not know"),
        ({"format": "something-else"}, "is not a tapvid-annotator backup"),
    ):
        (backup / MANIFEST).write_text(json.dumps({**manifest, **change}))
        assert main(["restore", str(backup), *fresh]) == 2
        assert message in capsys.readouterr().err
    (backup / MANIFEST).write_text("{not json")
    assert main(["restore", str(backup), *fresh]) == 2
    assert "cannot be read as JSON" in capsys.readouterr().err
    assert not (tmp_path / "fresh").exists()


def test_with_media_on_s3_backup_and_restore_refuse_and_say_what_to_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _sqlite_data(tmp_path, monkeypatch, "data")
    monkeypatch.setenv("TAPVID_MEDIA_URL", "s3://bucket/team")
    for args in (["backup", "--output", str(tmp_path / "out")], ["restore", str(tmp_path)]):
        assert main([*args, *data]) == 2
        err = capsys.readouterr().err
        assert "TAPVID_MEDIA_URL=s3://bucket/team" in err and "pg_dump" in err, err
    assert not (tmp_path / "out").exists() and not (tmp_path / "data").exists()


def test_missing_media_is_a_warning_and_an_older_backup_is_migrated(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _sqlite_data(tmp_path, monkeypatch, "data")
    monkeypatch.setenv("TAPVID_FLOW_ENGINE", "off")
    assert main(["project", "create", "P", *data]) == 0
    clip = write_video(make_frames(6, 48, 64), tmp_path / "clip.mp4")
    assert main(["video", "add", "--project", "1", str(clip), *data]) == 0
    (tmp_path / "data" / "media" / "videos" / "1" / "frames" / "000003.jpg").unlink()
    (tmp_path / "data" / "media" / "uploads" / "stray.part").write_bytes(b"x")
    (tmp_path / "data" / "media" / "videos" / "7").mkdir()  # no video 7 in the database
    capsys.readouterr()

    backup = tmp_path / "backup"
    assert main(["backup", "--output", str(backup), *data]) == 0
    assert "warning: video 1: 1 of 6 frames are missing" in capsys.readouterr().err
    manifest = json.loads((backup / MANIFEST).read_text())
    assert manifest["warnings"] == ["video 1: 1 of 6 frames are missing"]
    assert sorted(p.name for p in (backup / "media").iterdir()) == ["exports", "imports", "videos"]
    assert [p.name for p in (backup / "media" / "videos").iterdir()] == ["1"]

    # The backup's database one schema revision back, as an older version would have made it.
    older = Database(f"sqlite:///{backup / 'tapvid.sqlite3'}")
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    with older.writer.begin() as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "-1")
    with older.reader.connect() as connection:
        revision = connection.scalar(text("SELECT version_num FROM alembic_version"))
    older.dispose()
    head = _migrations()[0]
    assert revision != head
    (backup / MANIFEST).write_text(json.dumps({**manifest, "alembic_revision": revision}))

    target = _sqlite_data(tmp_path, monkeypatch, "restored")
    assert main(["restore", str(backup), *target]) == 0
    captured = capsys.readouterr()
    assert f"at schema {revision}, migrated to {head}" in captured.out
    assert "warning: video 1: 1 of 6 frames are missing" in captured.err
    restored = Database(f"sqlite:///{tmp_path / 'restored' / 'tapvid.sqlite3'}")
    with restored.reader.connect() as connection:
        assert connection.scalar(text("SELECT version_num FROM alembic_version")) == head
        assert connection.scalar(text("SELECT status FROM videos WHERE id = 1")) == "ready"
    restored.dispose()
    frames = tmp_path / "restored" / "media" / "videos" / "1" / "frames"
    assert sorted(p.name for p in frames.iterdir()) == [f"{t:06d}.jpg" for t in range(6) if t != 3]


def test_a_video_deleted_after_the_snapshot_is_seen_even_when_its_id_comes_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What makes a backup take another round: the live database, asked after the copy,
    no longer has a video of the snapshot (so its files may have gone mid-copy)."""
    data = _sqlite_data(tmp_path, monkeypatch, "data")
    assert main(["project", "create", "P", *data]) == 0
    clip = write_video(make_frames(4, 48, 64), tmp_path / "clip.mp4")
    assert main(["video", "add", "--project", "1", str(clip), *data]) == 0
    db = Database(f"sqlite:///{tmp_path / 'data' / 'tapvid.sqlite3'}")
    try:
        with db.reader.connect() as connection:
            snapshot = _references(connection)
            assert list(snapshot.videos) == [1]
            assert _changed_meanwhile(connection, snapshot) == []
        with db.write() as session:
            session.execute(delete(Video))
            session.commit()
        with db.reader.connect() as connection:
            assert _changed_meanwhile(connection, snapshot) == ["video 1 was deleted"]
        with db.write() as session:  # a new video given the same id
            session.add(Video(id=1, project_id=1, name="other", source_kind="video"))
            session.commit()
        with db.reader.connect() as connection:
            assert _changed_meanwhile(connection, snapshot) == ["video 1 was deleted"]
    finally:
        db.dispose()
