"""Work done from the command line on the local data directory: ingesting a file now.

The same services and job functions as the HTTP API, run in this process with a progress bar,
so a CLI import and an upload store exactly the same thing.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

from server.config import Settings


def add_video_file(settings: Settings, project_id: int, path: Path, *, quiet: bool = False) -> int:
    """Store and ingest one video file or folder of images now; return the video id."""
    from tqdm import tqdm

    from server.app import open_storage
    from server.jobs.queue import JobContext, claim, run_job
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
    with tqdm(total=1.0, desc=f"ingest {path.name}", disable=quiet, unit="") as bar:

        def show(fraction: float) -> None:
            bar.n = round(fraction, 3)
            bar.refresh()

        if claim(db, job.id):
            run_job(JobContext(db, media, settings, listener=show), job.id)
        show(1.0)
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
