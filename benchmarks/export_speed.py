"""Export benchmark: seconds and peak memory of a TAP-Vid export at two project sizes.

Builds a synthetic project in a temporary data folder (SQLite): ``--videos`` ready videos of
``--frames`` frames at 854x480 (JPEG frames as ingest stores them, rendered by
``scenes.gentle`` from ``--distinct`` seeds and hard-linked for the other videos, so
building it is cheap; every video is still read and decoded on its own) with ``--tracks``
ground-truth tracks each. Then it exports the first ``--small`` videos and all of them with
``server.datasets.export.write_export`` (the code behind the CLI and the export job), each
in a fresh process so that its peak RSS is its own, and prints seconds, frames/s, peak RSS
and the file size. Memory bounded by one video shows as the same peak at both sizes.

    .venv/bin/python benchmarks/export_speed.py --videos 200 --small 50
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def build(data_dir: Path, n_videos: int, n_frames: int, n_tracks: int, distinct: int) -> None:
    """The synthetic project: project 1 with ``n_videos`` ready videos and their tracks."""
    from scenes.gentle import make_video
    from server.app import open_storage
    from server.config import Settings
    from server.datasets.imports import imported_track_fields
    from server.db.models import Track, Video
    from server.schemas.projects import ProjectCreate
    from server.services.projects import create_project

    height, width = 480, 854
    db, media = open_storage(Settings.from_env(env={}, data_dir=data_dir))
    with db.write() as session:
        project_id = create_project(session, data=ProjectCreate(name="bench"), user=None).id
    sources = []
    rng = np.random.default_rng(0)
    for seed in range(distinct):
        video = make_video(seed=seed, n_frames=n_frames, height=height, width=width)
        folder = data_dir / "sources" / str(seed)
        folder.mkdir(parents=True)
        for t, frame in enumerate(video.iter_frames()):
            ok, data = cv2.imencode(
                ".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92]
            )
            assert ok
            (folder / f"{t:06d}.jpg").write_bytes(data.tobytes())
        truth = video.sample_tracks(n_tracks, rng)
        sources.append((folder, truth.points / (width, height), truth.occluded))
    for i in range(n_videos):
        folder, points, occluded = sources[i % distinct]
        with db.write() as session:
            row = Video(
                project_id=project_id,
                name=f"synthetic-{i:04d}",
                source_kind="video",
                status="ready",
                progress=1.0,
                n_frames=n_frames,
                width=width,
                height=height,
                fps=25.0,
            )
            session.add(row)
            session.flush()
            frames = media.frames_dir(row.id)
            frames.mkdir(parents=True)
            for t in range(n_frames):
                os.link(folder / f"{t:06d}.jpg", frames / f"{t:06d}.jpg")
            session.add_all(
                Track(
                    video_id=row.id,
                    state="accepted",
                    interpolation="imported",
                    **imported_track_fields(points[n], occluded[n], width, height),
                )
                for n in range(n_tracks)
            )
            session.commit()
    db.dispose()


def child(data_dir: Path, n_videos: int, fmt: str, resolution: str, output: Path) -> None:
    """One export in this (fresh) process; prints its measurements as JSON."""
    from server.app import open_storage
    from server.config import Settings
    from server.datasets.export import write_export

    db, media = open_storage(Settings.from_env(env={}, data_dir=data_dir))
    baseline = _rss_mib()
    start = time.perf_counter()
    summary = write_export(
        db,
        media,
        project_id=1,
        fmt=fmt,  # type: ignore[arg-type]
        resolution=256 if resolution == "256" else "native",
        tracks="accepted",
        video_ids=list(range(1, n_videos + 1)),
        shards=10,
        output=output,
    )
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    size = (
        sum(p.stat().st_size for p in output.iterdir())
        if output.is_dir()
        else output.stat().st_size
    )
    print(
        json.dumps(
            {
                "videos": summary["videos"],
                "frames": summary["frames"],
                "seconds": seconds,
                "baseline_mib": baseline,
                "peak_mib": peak,
                "bytes": size,
            }
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=200, help="videos in the project")
    parser.add_argument("--small", type=int, default=50, help="videos in the smaller export")
    parser.add_argument("--frames", type=int, default=100, help="frames per video")
    parser.add_argument("--tracks", type=int, default=30, help="tracks per video")
    parser.add_argument("--distinct", type=int, default=2, help="distinct rendered videos")
    parser.add_argument("--format", default="tapvid-davis")
    parser.add_argument("--resolution", choices=["256", "native"], default="256")
    parser.add_argument(
        "--child", nargs=3, metavar=("DATA_DIR", "N", "OUTPUT"), help=argparse.SUPPRESS
    )
    args = parser.parse_args()
    if args.child:
        data_dir, n, output = args.child
        child(Path(data_dir), int(n), args.format, args.resolution, Path(output))
        return
    with tempfile.TemporaryDirectory() as folder:
        data_dir = Path(folder) / "data"
        start = time.perf_counter()
        build(data_dir, args.videos, args.frames, args.tracks, args.distinct)
        print(
            f"built {args.videos} videos x {args.frames} frames (854x480), {args.tracks} "
            f"tracks each, in {time.perf_counter() - start:.0f} s"
        )
        print(f"export {args.format} at {args.resolution}:")
        print(
            f"{'videos':>7} {'frames':>7} {'seconds':>8} {'frames/s':>9} {'peak RSS':>10} "
            f"{'above start':>12} {'file':>9}"
        )
        for n in (args.small, args.videos):
            output = Path(folder) / f"export-{n}"
            result = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--format",
                    args.format,
                    "--resolution",
                    args.resolution,
                    "--child",
                    str(data_dir),
                    str(n),
                    str(output),
                ],
                check=True,
                capture_output=True,
                text=True,
            )
            r = json.loads(result.stdout.strip().splitlines()[-1])
            print(
                f"{r['videos']:>7} {r['frames']:>7} {r['seconds']:>8.1f} "
                f"{r['frames'] / r['seconds']:>9.0f} {r['peak_mib']:>7.0f} MiB "
                f"{r['peak_mib'] - r['baseline_mib']:>8.0f} MiB {r['bytes'] / 2**30:>5.2f} GiB"
            )
            if output.is_dir():
                shutil.rmtree(output)
            else:
                output.unlink()


if __name__ == "__main__":
    main()
