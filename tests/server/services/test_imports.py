"""Queuing a dataset import (``server.services.imports.create_import``): its file is stored
(with media on S3, uploaded) while no database transaction is open, the import reading
``queued`` meanwhile; a file that cannot be stored leaves nothing; an import that never got
its job (its upload left unfinished) reads ``failed`` once ``UPLOAD_GRACE`` has passed."""

from __future__ import annotations

import pickle
from datetime import timedelta

import numpy as np
import pytest
from sqlalchemy import func, select

from server.api.routes.imports import NO_IMPORT_JOB, import_public
from server.config import Settings
from server.db.engine import Database
from server.db.models import UPLOAD_GRACE, Import, Job, utcnow
from server.media.local import LocalMedia
from server.schemas.projects import ProjectCreate
from server.services.imports import create_import, get_import
from server.services.projects import create_project
from tests.server.services.watched import WatchedMedia


def _create(db: Database, media: LocalMedia) -> Import:
    with db.write() as session:
        project_id = create_project(session, data=ProjectCreate(name="P"), user=None, leads=()).id
    upload = media.new_upload_path(".pkl")
    upload.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "video": np.full((4, 8, 8, 3), 90, np.uint8),
        "points": np.full((2, 4, 2), 0.5, np.float32),
        "occluded": np.zeros((2, 4), bool),
    }
    upload.write_bytes(pickle.dumps({"clip": record}, protocol=4))
    with db.write() as session:
        row = create_import(
            session,
            media=media,
            project_id=project_id,
            fmt="tapvid-davis",
            upload=upload,
            filename="davis.pkl",
            track_state="accepted",
            user=None,
        )
        public = import_public(row)
    assert not upload.exists()
    assert public.status == "queued"
    return row


def _status(db: Database, import_id: int) -> tuple[str, str | None]:
    with db.read() as session:
        public = import_public(get_import(session, import_id=import_id))
        return public.status, public.error


def test_the_file_is_stored_with_no_transaction_open(db: Database, settings: Settings) -> None:
    seen = []

    def during(import_id: int) -> None:
        with db.read() as session:
            jobs = session.scalar(select(func.count()).select_from(Job))
        seen.append((db.writer.pool.checkedout(), jobs, _status(db, import_id)))

    row = _create(db, WatchedMedia(settings.media_root, during))
    assert seen == [(0, 0, ("queued", None))]
    with db.read() as session:
        job = session.get(Job, get_import(session, import_id=row.id).job_id)
        assert job is not None and (job.kind, job.payload) == ("import", {"import_id": row.id})


def test_a_file_that_cannot_be_stored_leaves_nothing(db: Database, settings: Settings) -> None:
    def during(import_id: int) -> None:
        raise OSError("no space left on the media store")

    with pytest.raises(OSError, match="no space left"):
        _create(db, WatchedMedia(settings.media_root, during))
    with db.read() as session:
        assert session.scalar(select(func.count()).select_from(Import)) == 0
        assert session.scalar(select(func.count()).select_from(Job)) == 0


def test_an_import_that_never_got_its_job_reads_failed(db: Database, settings: Settings) -> None:
    row = _create(db, LocalMedia(settings.media_root))
    with db.write() as session:  # as a process stopped during the upload leaves it
        stored = session.get(Import, row.id)
        assert stored is not None
        stored.job_id = None
        session.commit()
    assert _status(db, row.id) == ("queued", None)
    with db.write() as session:
        stored = session.get(Import, row.id)
        assert stored is not None
        stored.created_at = utcnow() - UPLOAD_GRACE - timedelta(minutes=1)
        session.commit()
    assert _status(db, row.id) == ("failed", NO_IMPORT_JOB)
