"""Run this job here, with a progress bar: the CLI's way of running a job without a worker.

``run_here`` runs a committed job in this process and shows its progress with a bar;
``add_video_file`` stores and ingests one video that way (``video add``, the demo).

The same services and job bodies as the HTTP API, so a CLI import and an upload store
exactly the same thing. Where a worker (a running ``serve`` or ``worker``) claims the job
first, the bar follows that run instead.
"""

from __future__ import annotations

import shutil
import time
import zipfile
from pathlib import Path

from server.config import Settings
from server.db.engine import Database
from server.db.models import Job
from server.media import MediaStore

POLL_S = 0.5


def run_here(
    settings: Settings,
    db: Database,
    media: MediaStore,
    job_id: int,
    *,
    description: str,
    quiet: bool = False,
) -> Job:
    """Run job ``job_id`` now, showing its progress; return its row once done or failed."""
    from tqdm import tqdm

    from server.jobs.runner import Runner

    with tqdm(total=1.0, desc=description, disable=quiet, unit="") as bar:

        def show(fraction: float) -> None:
            bar.n = round(fraction, 3)
            bar.refresh()

        Runner(db, media, settings).run(job_id, listener=show)
        while True:
            with db.read() as session:
                job = session.get(Job, job_id)
                assert job is not None
            if job.status in ("done", "failed"):
                break
            show(job.progress)
            time.sleep(POLL_S)
        if job.status == "done":
            show(1.0)
    return job


def add_video_file(settings: Settings, project_id: int, path: Path, *, quiet: bool = False) -> int:
    """Store and ingest one video file or folder of images now; return the video id."""
    from server.app import open_storage
    from server.services.videos import add_video, get_video

    db, media = open_storage(settings)
    if not path.exists():
        raise SystemExit(f"error: {path} does not exist")
    upload = media.new_upload_path(".zip" if path.is_dir() else path.suffix)
    if path.is_dir():
        with zipfile.ZipFile(upload, "w", zipfile.ZIP_STORED) as archive:
            for item in sorted(path.iterdir()):
                if item.is_file():
                    archive.write(item, item.name)
    else:
        shutil.copyfile(path, upload)
    with db.write() as session:
        video, job = add_video(
            session,
            media=media,
            settings=settings,
            project_id=project_id,
            upload=upload,
            filename=path.name,
            user=None,
        )
    run_here(settings, db, media, job.id, description=f"ingest {path.name}", quiet=quiet)
    with db.read() as session:
        video = get_video(session, video_id=video.id)
    if video.status != "ready":
        raise SystemExit(f"error: {path.name}: {video.error or video.status}")
    if not quiet:
        print(
            f"video {video.id} {video.name!r}: {video.n_frames} frames, "
            f"{video.width}x{video.height}, {video.fps:g} fps"
        )
    return video.id
