"""The dataset commands: ``export`` (a file, or a folder of kinetics shards), ``import`` of
what was exported, ``stats`` with its JSON and PNG, and readable errors."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
from sqlalchemy import func, select

from model.tapvid import read_dataset
from server.app import open_storage
from server.auth import Passwords
from server.cli.main import main
from server.cli.run_here import add_video_file
from server.config import Settings
from server.db.models import Track, Video
from server.schemas.projects import ProjectCreate
from server.schemas.tracks import TrackCreate
from server.services.projects import create_project
from server.services.tracks import create_track, prepare
from server.services.users import create_user
from tests.media_samples import make_frames, write_png_zip
from tests.server.api.test_exports_api import TRACKS


def _project_with_tracks(settings: Settings, tmp_path: Path) -> int:
    db, media = open_storage(settings)
    passwords = Passwords(settings.argon2_time_cost, settings.argon2_memory_kib)
    with db.write() as session:
        user = create_user(
            session, passwords=passwords, username="ann", password="long-enough", role="annotator"
        )
        project_id = create_project(session, data=ProjectCreate(name="P"), user=None).id
    clip = write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip")
    video_id = add_video_file(settings, project_id, clip, quiet=True)
    for keyframes in TRACKS:
        data = TrackCreate(keyframes=keyframes)
        with db.read() as session:
            prepared = prepare(
                session,
                media=media,
                video_id=video_id,
                keyframes=keyframes,
                interpolation=data.interpolation,
            )
        with db.write() as session:
            create_track(session, prepared=prepared, data=data, user=user)
    db.dispose()
    return project_id


def _counts(settings: Settings) -> tuple[int, int]:
    db, _ = open_storage(settings)
    with db.read() as session:
        counts = (
            session.scalar(select(func.count(Video.id))),
            session.scalar(select(func.count(Track.id))),
        )
    db.dispose()
    return counts


def test_export_import_and_stats_commands(
    settings: Settings, tmp_path: Path, monkeypatch, capsys
) -> None:  # noqa: ANN001
    monkeypatch.setenv("TAPVID_DATABASE_URL", settings.database_url)
    data = ["--data-dir", str(settings.data_dir)]
    project = str(_project_with_tracks(settings, tmp_path))

    davis = tmp_path / "out" / "davis.pkl"
    args = ["export", "--project", project, "--format", "tapvid-davis", "--output", str(davis)]
    assert main([*args, "--resolution", "native", *data]) == 0
    out = capsys.readouterr().out
    assert "exported 0 videos" in out and "no video has accepted tracks" in out
    assert "skipped video 1 'clip.zip': no accepted tracks" in out
    assert main([*args, "--resolution", "native", "--tracks", "all", *data]) == 0
    assert "exported 1 videos, 2 tracks and 20 frames" in capsys.readouterr().out
    [(_, frames, points, occluded)] = read_dataset(davis, "tapvid-davis")

    shards = tmp_path / "kinetics"
    kinetics = ["export", "--project", project, "--format", "tapvid-kinetics", "--tracks", "all"]
    assert main([*kinetics, "--shards", "3", "--output", str(shards), *data]) == 0
    assert sorted(p.name for p in shards.iterdir()) == [f"000{i}_of_0003.pkl" for i in range(3)]

    assert (
        main(["import", "--project", project, "--format", "tapvid-davis", str(davis), *data]) == 0
    )
    assert "import 1: 1 videos and 2 tracks" in capsys.readouterr().out
    assert (
        main(["import", "--project", project, "--format", "tapvid-kinetics", str(shards), *data])
        == 0
    )
    assert "import 2: 1 videos and 2 tracks" in capsys.readouterr().out
    assert _counts(settings) == (3, 7)  # the never-visible track stays home

    again = tmp_path / "again.pkl"
    export_again = ["export", "--project", project, "--format", "tapvid-davis", "--videos", "2"]
    assert main([*export_again, "--resolution", "native", "--output", str(again), *data]) == 0
    [(_, frames2, points2, occluded2)] = read_dataset(again, "tapvid-davis")
    np.testing.assert_array_equal(frames2, frames)
    np.testing.assert_array_equal(points2, points)
    np.testing.assert_array_equal(occluded2, occluded)

    # Imported tracks are accepted: the default statistics see the two imported videos.
    assert main(["stats", "--project", project, "--output", str(tmp_path / "stats"), *data]) == 0
    assert "2 videos, 4 points (accepted tracks)" in capsys.readouterr().out
    stats = json.loads((tmp_path / "stats" / "stats.json").read_text())
    assert [v["video_id"] for v in stats["per_video"]] == [2, 3]
    assert (tmp_path / "stats" / "stats.png").read_bytes().startswith(b"\x89PNG")
    assert main(["stats", "--project", project, "--tracks", "all", *data]) == 0
    every = json.loads(capsys.readouterr().out)
    assert every["points"] == 6  # three videos named clip.zip: names stay unique
    assert [v["name"] for v in every["per_video"]] == [f"clip.zip (video {i})" for i in (1, 2, 3)]

    bad = tmp_path / "bad.pkl"
    bad.write_bytes(pickle.dumps({"v": {"video": np.zeros((2, 4, 4, 3), np.uint8)}}))
    assert main(["import", "--project", project, "--format", "tapvid-davis", str(bad), *data]) != 0
    assert "bad.pkl: video 'v': missing keys ['occluded', 'points']" in capsys.readouterr().err
    assert main(["import", "--project", "9", "--format", "tapvid-davis", str(davis), *data]) == 2
    assert "project 9 does not exist" in capsys.readouterr().err
    assert main([*args, "--videos", "7", *data]) == 2
    assert "videos 7 are not videos of project" in capsys.readouterr().err
    assert _counts(settings) == (3, 7)  # the never-visible track stays home
    media = settings.media_root
    assert list((media / "uploads").iterdir()) == [] and list((media / "imports").iterdir()) == []
