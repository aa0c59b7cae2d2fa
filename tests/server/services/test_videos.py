"""Adding a video (``server.services.videos.add_video``): its file is stored (with media on S3,
uploaded) while no database transaction is open; a video deleted meanwhile is refused with
its file removed; a file that cannot be stored leaves nothing; and a video whose upload a
stopped process left unfinished ends failed, saying so, once ``UPLOAD_GRACE`` has passed."""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import func, select

from server.config import Settings
from server.db.engine import Database
from server.db.models import UNFINISHED_UPLOAD, UPLOAD_GRACE, Job, Video, utcnow
from server.errors import Conflict
from server.jobs.worker import Workers
from server.media.local import LocalMedia
from server.schemas.projects import ProjectCreate
from server.services.projects import create_project
from server.services.videos import add_video, delete_video
from tests.media_samples import make_frames, write_png_zip
from tests.server.services.watched import WatchedMedia


def _project(db: Database) -> int:
    with db.write() as session:
        return create_project(session, data=ProjectCreate(name="P"), user=None, leads=()).id


def _add(db: Database, media: LocalMedia, settings: Settings, project_id: int) -> Video:
    upload = media.new_upload_path(".zip")
    write_png_zip(make_frames(6, 32, 48), upload)
    with db.write() as session:
        video, _ = add_video(
            session,
            media=media,
            settings=settings,
            project_id=project_id,
            upload=upload,
            filename="clip.zip",
            user=None,
        )
    assert not upload.exists()
    return video


def _count(db: Database, what: type) -> int:
    with db.read() as session:
        return session.scalar(select(func.count()).select_from(what))


def test_the_file_is_stored_with_no_transaction_open(db: Database, settings: Settings) -> None:
    seen = []

    def during(video_id: int) -> None:  # the video is committed, queued, no job yet
        with db.read() as session:
            video = session.get(Video, video_id)
            assert video is not None and video.status == "queued"
        seen.append((db.writer.pool.checkedout(), _count(db, Job)))

    media = WatchedMedia(settings.media_root, during)
    video = _add(db, media, settings, _project(db))
    assert seen == [(0, 0)]  # no connection of the writer held while the file was stored
    assert media.source_path(video.id) is not None
    with db.read() as session:
        (job,) = session.scalars(select(Job)).all()
        assert (job.kind, job.payload, job.status) == ("ingest", {"video_id": video.id}, "queued")


def test_a_video_deleted_while_its_file_is_stored_is_refused(
    db: Database, settings: Settings
) -> None:
    def during(video_id: int) -> None:  # a lead deletes it from the list meanwhile
        with db.write() as session:
            assert delete_video(session, media=media, video_id=video_id) is True

    media = WatchedMedia(settings.media_root, during)
    with pytest.raises(Conflict, match="was deleted while its file was being stored"):
        _add(db, media, settings, _project(db))
    assert (_count(db, Video), _count(db, Job)) == (0, 0)
    assert not any((settings.media_root / "videos").iterdir())  # its file went again


def test_a_file_that_cannot_be_stored_leaves_nothing(db: Database, settings: Settings) -> None:
    def during(video_id: int) -> None:
        raise OSError("no space left on the media store")

    media = WatchedMedia(settings.media_root, during)
    with pytest.raises(OSError, match="no space left"):
        _add(db, media, settings, _project(db))
    assert (_count(db, Video), _count(db, Job)) == (0, 0)


def test_a_video_whose_upload_never_finished_ends_failed(db: Database, settings: Settings) -> None:
    """Queued with no ingest job past the grace: the process adding it stopped during the
    upload. A queued one with its job, or within the grace, is left alone."""
    project_id = _project(db)
    media = LocalMedia(settings.media_root)
    stored = _add(db, media, settings, project_id)  # queued, with its ingest job
    old = utcnow() - UPLOAD_GRACE - timedelta(minutes=1)
    with db.write() as session:
        session.get(Video, stored.id).created_at = old  # type: ignore[union-attr]
        lost = Video(project_id=project_id, name="lost", source_kind="video", created_at=old)
        fresh = Video(project_id=project_id, name="fresh", source_kind="video")
        session.add_all([lost, fresh])
        session.commit()
    workers = Workers(db, media, settings)  # not started: its dispatcher's check, called here
    assert workers.fail_unfinished_uploads() == 1
    assert workers.fail_unfinished_uploads() == 0
    with db.read() as session:
        states = {v.name: (v.status, v.error) for v in session.scalars(select(Video))}
    assert states == {
        "clip.zip": ("queued", None),
        "lost": ("failed", UNFINISHED_UPLOAD),
        "fresh": ("queued", None),
    }
    with db.write() as session:  # and a lead can delete it
        assert delete_video(session, media=media, video_id=lost.id) is True
