"""The dataset commands of ``tapvid-annotator``: ``export``, ``import`` and ``stats``.

They work on the local data directory with the same code as the API (``server.datasets``;
imports go through the same service and job, run here by ``server.cli.run_here``), with
a progress bar. ``server.cli.main`` adds them
to its parser through ``add_commands``. Pickles are loaded by the restricted unpickler
(``model.tapvid.safe_pickle``), which runs no code from the file.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from model.tapvid.formats import FORMATS, SHARD_PATTERN
from server.config import Settings

AddCommand = Callable[[str, Callable[[argparse.Namespace], int], str], argparse.ArgumentParser]


def _settings(args: argparse.Namespace) -> Settings:
    return Settings.from_env(data_dir=args.data_dir)


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def _id_list(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected ids like 1,2,5, got {text!r}") from exc


def cmd_export(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.app import open_storage
    from server.datasets.export import write_export
    from server.services.exports import check_export_videos
    from server.services.projects import get_project

    db, media = open_storage(_settings(args))
    with db.read() as session:
        get_project(session, project_id=args.project)
        video_ids = None
        if args.videos is not None:
            video_ids = check_export_videos(session, project_id=args.project, video_ids=args.videos)
    output: Path = args.output
    if args.format != "tapvid-kinetics" and output.is_dir():
        return _fail(f"{output} is a folder; {args.format} is one file: name it")
    output.parent.mkdir(parents=True, exist_ok=True)
    resolution = 256 if args.resolution == "256" else "native"
    with tqdm(total=0, unit="frame", desc=f"export {args.format}") as bar:

        def show(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        summary = write_export(
            db,
            media,
            project_id=args.project,
            fmt=args.format,
            resolution=resolution,
            tracks=args.tracks,
            video_ids=video_ids,
            shards=args.shards,
            output=output,
            on_progress=show,
        )
    db.dispose()
    size = "256x256" if resolution == 256 else "native resolution"
    print(
        f"exported {summary['videos']} videos, {summary['tracks']} tracks and "
        f"{summary['frames']} frames ({args.format}, {size}, {args.tracks} tracks) to {output}"
    )
    _print_skipped(summary)
    return 0


def _print_skipped(summary: dict[str, Any]) -> None:
    for skipped in summary["skipped"]:
        print(f"  skipped video {skipped['video_id']} {skipped['name']!r}: {skipped['reason']}")
    if summary["note"]:
        print(f"note: {summary['note']}")


def cmd_import(args: argparse.Namespace) -> int:
    from server.app import open_storage
    from server.cli.run_here import run_here
    from server.db.models import Import
    from server.services.imports import create_import

    settings = _settings(args)
    db, media = open_storage(settings)
    path: Path = args.path
    if not path.exists():
        return _fail(f"{path} does not exist")
    if path.is_dir():  # a kinetics folder: its shard files only
        upload = media.new_upload_path("")
        upload.mkdir()
        for shard in path.iterdir():
            if SHARD_PATTERN.match(shard.name):
                shutil.copyfile(shard, upload / shard.name)
    else:
        upload = media.new_upload_path(path.suffix)
        shutil.copyfile(path, upload)
    with db.write() as session:
        row = create_import(
            session,
            media=media,
            project_id=args.project,
            fmt=args.format,
            upload=upload,
            filename=path.name,
            track_state=args.state,
            user=None,
        )
    assert row.job_id is not None
    job = run_here(settings, db, media, row.job_id, description=f"import {path.name}")
    with db.read() as session:
        summary = session.get(Import, row.id).summary  # type: ignore[union-attr]
    db.dispose()
    if job.status == "failed":
        return _fail(str(job.error))
    print(
        f"import {row.id}: {len(summary['videos'])} videos and {summary['tracks']} tracks "
        f"({args.format}, tracks {args.state}) from {path.name}; video ids "
        f"{', '.join(map(str, summary['videos'])) or '-'}"
    )
    return 0


def cmd_stats(args: argparse.Namespace) -> int:
    from server.app import open_storage
    from server.services.stats import stats

    db, _ = open_storage(_settings(args))
    with db.read() as session:
        summary, dataset = stats(session, project_id=args.project, tracks=args.tracks)
    db.dispose()
    if args.output is None:
        print(json.dumps(summary, indent=2))
        return 0
    from model.tapvid.plots import plot_stats

    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "stats.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_stats(dataset, args.output / "stats.png")
    print(f"{summary['videos']} videos, {summary['points']} points ({args.tracks} tracks)")
    for key, label in (
        ("points_per_video", "points per video"),
        ("diameter", "trajectory diameter (fraction of the image)"),
        ("segments", "visible segments per track"),
        ("occluded_fraction", "fraction of frames occluded"),
        ("clusters_per_video", "trajectory clusters per video"),
    ):
        d = summary[key]
        if d["count"]:
            print(
                f"  {label}: mean {d['mean']:.3g}, median {d['median']:.3g}, "
                f"range {d['min']:.3g}..{d['max']:.3g}"
            )
    _print_skipped({"skipped": summary["skipped"], "note": summary["note"]})
    print(f"wrote {args.output / 'stats.json'} and {args.output / 'stats.png'}")
    return 0


def add_commands(add: AddCommand) -> None:
    """Add ``export``, ``import`` and ``stats`` through ``server.cli.main``'s ``add``."""
    sub = add("export", cmd_export, "export a project as a TAP-Vid dataset")
    sub.add_argument("--project", type=int, required=True, help="project id")
    sub.add_argument("--format", required=True, choices=FORMATS)
    sub.add_argument(
        "--resolution",
        choices=["256", "native"],
        default="256",
        help="256: frames resized to 256x256 (default, as TAP-Vid ships); native: as stored",
    )
    sub.add_argument(
        "--tracks",
        choices=["accepted", "all"],
        default="accepted",
        help="accepted tracks only (default) or tracks in every state",
    )
    sub.add_argument("--videos", type=_id_list, help="video ids, e.g. 1,2,5 (default: all)")
    sub.add_argument("--shards", type=int, default=10, help="tapvid-kinetics shard count")
    sub.add_argument(
        "--output", type=Path, required=True, help="a file; for tapvid-kinetics a folder"
    )

    sub = add("import", cmd_import, "import a TAP-Vid dataset")
    sub.add_argument("--project", type=int, required=True, help="project id")
    sub.add_argument("--format", required=True, choices=FORMATS)
    sub.add_argument(
        "--state",
        choices=["accepted", "draft"],
        default="accepted",
        help="the state imported tracks get (default accepted)",
    )
    sub.add_argument(
        "path", type=Path, help="the pickle; for tapvid-kinetics the shard folder or a zip"
    )

    sub = add("stats", cmd_stats, "dataset statistics of a project: JSON and PNG plots")
    sub.add_argument("--project", type=int, required=True, help="project id")
    sub.add_argument("--tracks", choices=["accepted", "all"], default="accepted")
    sub.add_argument(
        "--output", type=Path, help="folder for stats.json and stats.png (default: JSON to stdout)"
    )
