"""The console script: users, projects, videos from files and folders, and the demo."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import pytest
from sqlalchemy import select

from server.cli.demo import DEMO_USERS, ensure_demo
from server.cli.main import main
from server.config import Settings
from server.db.engine import Database
from server.db.models import Project, User, Video
from tests.media_samples import make_frames, write_video


def _env_settings(monkeypatch, settings: Settings) -> list[str]:  # noqa: ANN001
    monkeypatch.setenv("TAPVID_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("TAPVID_ARGON2_TIME_COST", "1")
    monkeypatch.setenv("TAPVID_ARGON2_MEMORY_KIB", "8192")
    return ["--data-dir", str(settings.data_dir)]


def test_users_projects_and_videos(settings: Settings, tmp_path: Path, monkeypatch, capsys) -> None:  # noqa: ANN001
    data = _env_settings(monkeypatch, settings)
    assert main(["user", "add", "ada", "--role", "lead", "--password", "long-enough", *data]) == 0
    assert main(["user", "add", "ada", "--role", "lead", "--password", "long-enough", *data]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["project", "create", "Birds", "--max-objects", "5", *data]) == 0
    folder = tmp_path / "seq"
    folder.mkdir()
    for t, frame in enumerate(make_frames(4, 48, 64)):
        cv2.imwrite(str(folder / f"{t:05d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    clip = write_video(make_frames(6, 48, 64), tmp_path / "clip.mp4")
    assert main(["video", "add", "--project", "1", str(folder), str(clip), *data]) == 0
    out = capsys.readouterr().out
    assert "4 frames, 64x48" in out and "6 frames, 64x48" in out
    db = Database(settings.sqlalchemy_url)
    with db.read() as session:
        assert session.scalar(select(User.role).where(User.username == "ada")) == "lead"
        assert session.scalar(select(Project.max_objects)) == 5
        videos = session.scalars(select(Video).order_by(Video.id)).all()
        assert [(v.name, v.status, v.n_frames) for v in videos] == [
            ("seq", "ready", 4),
            ("clip.mp4", "ready", 6),
        ]
    db.dispose()
    assert main(["video", "add", "--project", "9", str(clip), *data]) == 2
    assert "project 9 does not exist" in capsys.readouterr().err


def test_cli_errors_are_readable(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "video",
            "add",
            "--project",
            "1",
            str(tmp_path / "missing.mp4"),
            "--data-dir",
            str(tmp_path / "d"),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0 and "does not exist" in result.stderr
    short = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "user",
            "add",
            "x",
            "--role",
            "lead",
            "--password",
            "short",
            "--data-dir",
            str(tmp_path / "d"),
        ],
        capture_output=True,
        text=True,
    )
    assert short.returncode != 0 and "at least 8 characters" in short.stderr
    for name in ("bad name", "ip:1.2.3.4", "x" * 65):  # names the API refuses too
        args = ["user", "add", name, "--role", "lead", "--password", "long-enough"]
        refused = subprocess.run(
            [sys.executable, "-m", "server.cli", *args, "--data-dir", str(tmp_path / "d")],
            capture_output=True,
            text=True,
        )
        assert refused.returncode != 0 and "username" in refused.stderr, (name, refused.stderr)


def test_demo_is_complete_and_idempotent(settings: Settings) -> None:
    project_id = ensure_demo(settings)
    assert ensure_demo(settings) == project_id
    db = Database(settings.sqlalchemy_url)
    with db.read() as session:
        assert sorted(session.scalars(select(User.username))) == sorted(u[0] for u in DEMO_USERS)
        videos = session.scalars(select(Video)).all()
        assert [(v.status, v.n_frames, v.width, v.height) for v in videos] == [
            ("ready", 120, 640, 360)
        ]
    db.dispose()


def test_project_leads_and_members_from_the_command_line(
    settings: Settings,
    monkeypatch,
    capsys,  # noqa: ANN001
) -> None:
    data = _env_settings(monkeypatch, settings)
    for name, role in (("ada", "lead"), ("bob", "annotator"), ("cy", "lead")):
        assert main(["user", "add", name, "--role", role, "--password", "long-enough", *data]) == 0
    assert main(["project", "create", "All leads", *data]) == 0
    assert "leads: ada, cy" in capsys.readouterr().out  # default: every active lead account
    assert main(["project", "create", "Ada's", "--lead", "ada", *data]) == 0
    with pytest.raises(SystemExit, match="no user named 'zed'"):
        main(["project", "create", "Nobody's", "--lead", "zed", *data])
    capsys.readouterr()
    assert main(["member", "add", "--project", "2", "bob", "--role", "reviewer", *data]) == 0
    assert main(["member", "set", "--project", "2", "bob", "--role", "annotator", *data]) == 0
    assert main(["member", "list", "--project", "2", *data]) == 0
    assert capsys.readouterr().out.splitlines()[-2:] == ["ada\tlead", "bob\tannotator"]
    with pytest.raises(SystemExit, match="last lead of project 2"):
        main(["member", "remove", "--project", "2", "ada", *data])
    with pytest.raises(SystemExit, match="already a member"):
        main(["member", "add", "--project", "2", "bob", "--role", "lead", *data])
    assert main(["member", "remove", "--project", "2", "bob", *data]) == 0
    assert "bob is removed from project 2" in capsys.readouterr().out
