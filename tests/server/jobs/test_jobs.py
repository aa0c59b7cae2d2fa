"""The job system on its real parts (Huey on SQLite and on Redis, SQLite and PostgreSQL):
queues by kind, the outbox, lost messages, retries after a transient failure, time limits
and the ``worker`` command's checks. The worker processes themselves, killed mid-job, are in
``test_workers_redis.py``."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, select, text, update

from server.app import open_storage
from server.cli.main import main
from server.config import Settings
from server.db.engine import Database
from server.db.models import Job, Video, utcnow
from server.jobs.outbox import QUEUES, enqueue
from server.jobs.worker import Workers
from server.media import MediaStore
from server.services.videos import add_video
from tests.live import LiveServer
from tests.media_samples import make_frames, write_png_zip
from tests.server.queues import redis_queue


@pytest.fixture
def queue() -> Iterator[dict[str, str]]:
    yield from redis_queue()


def _wait(condition: Callable[[], Any], what: str, timeout: float = 60) -> Any:
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)
    return value


def _job(db: Database, job_id: int) -> Job:
    with db.read() as session:
        job = session.get(Job, job_id)
        assert job is not None
        return job


def _add_video(db: Database, media: MediaStore, settings: Settings, tmp_path: Path) -> int:
    """A 6-frame video stored and its ingest job committed, as an upload does; the job id."""
    upload = media.new_upload_path(".zip")
    write_png_zip(make_frames(6, 32, 48), upload)
    with db.write() as session:
        _, job = add_video(
            session,
            media=media,
            settings=settings,
            project_id=_project(db),
            upload=upload,
            filename="clip.zip",
            user=None,
        )
    return job.id


def _project(db: Database) -> int:
    from server.schemas.projects import ProjectCreate
    from server.services.projects import create_project

    with db.write() as session:
        return create_project(session, data=ProjectCreate(name="P"), user=None, leads=()).id


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_a_long_flow_job_holds_up_no_ingest_and_no_export(
    database_url: str, settings: Settings, tmp_path: Path
) -> None:
    """One worker thread per queue, and a flow job that cannot finish (its video's row is
    locked elsewhere): meanwhile another video ingests and an export finishes. On one shared
    queue they would wait for the flow."""
    settings = dataclasses.replace(settings, workers=1)
    with LiveServer(settings) as live:
        live.seed()
        upload = live.upload(write_png_zip(make_frames(6, 32, 48), tmp_path / "a.zip"))
        first = live.wait_video(upload.json()["id"])["id"]
        with live.client("lead") as client:  # its own flow job over (flow is off here)
            _wait(
                lambda: client.get(f"/api/videos/{first}").json()["flow_status"] == "failed",
                "the first video's flow job",
            )
        holder = create_engine(database_url).connect()  # in a transaction until rolled back
        holder.execute(text("SELECT id FROM videos WHERE id = :id FOR UPDATE"), {"id": first})
        try:
            with live.db.write() as session:
                flow = enqueue(session, "flow", {"video_id": first}).id
                session.commit()
            live.app.state.tapvid.workers.wake()
            _wait(lambda: _job(live.db, flow).status == "running", "the flow job to start")
            second = live.upload(write_png_zip(make_frames(6, 32, 48), tmp_path / "b.zip"))
            assert live.wait_video(second.json()["id"])["status"] == "ready"
            with live.client("lead") as client:
                export = client.post(
                    f"/api/projects/{live.project_id}/exports", json={"format": "tapvid-davis"}
                ).json()
                status = _wait(
                    lambda: (
                        client.get(f"/api/exports/{export['id']}").json()["status"]
                        in ("done", "failed")
                        and client.get(f"/api/exports/{export['id']}").json()["status"]
                    ),
                    "the export",
                )
            assert status == "done"
            assert _job(live.db, flow).status == "running"  # all along
            holder.rollback()
            _wait(lambda: _job(live.db, flow).status == "done", "the flow job")
        finally:
            holder.close()
            holder.engine.dispose()


def test_the_model_queue_runs_one_job_at_a_time_per_process(settings: Settings) -> None:
    db, media = open_storage(settings)
    workers = Workers(db, media, settings, concurrency=3)
    try:
        consumers = workers.engine.consumers(QUEUES, 3)
        assert [c.workers for c in consumers] == [3, 3, 3, 3, 3, 1]  # ingest ... score, model
    finally:
        workers.stop()
        db.dispose()


@pytest.mark.parametrize("on", ["embedded", "redis"])
def test_a_committed_job_is_sent_and_run_when_a_dispatcher_comes(
    on: str, settings: Settings, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    """The outbox: a job committed while no process dispatches (the API died right after
    the commit, say) waits in the jobs table, and the next dispatcher sends it."""
    if on == "redis":
        settings = dataclasses.replace(settings, **request.getfixturevalue("queue"))
    db, media = open_storage(settings)
    job_id = _add_video(db, media, settings, tmp_path)
    job = _job(db, job_id)
    assert (job.status, job.sent_at) == ("queued", None)
    workers = Workers(db, media, settings)
    assert workers.engine.waiting("ingest") == 0  # nothing was sent
    workers.start()
    try:
        _wait(lambda: _job(db, job_id).status == "done", "the ingest")
        job = _job(db, job_id)
        assert job.sent_at is not None and job.attempts == 1
        with db.read() as session:
            video = session.scalars(select(Video)).one()
            assert (video.status, video.n_frames) == ("ready", 6)
    finally:
        workers.stop()
        db.dispose()


def test_a_job_whose_message_was_lost_is_sent_again(
    settings: Settings, queue: dict[str, str], tmp_path: Path
) -> None:
    """A job marked sent whose message is in no queue (Redis restarted: it keeps nothing
    on disk) is sent again once a lease has passed."""
    settings = dataclasses.replace(settings, **queue, job_lease_s=1.0)
    db, media = open_storage(settings)
    job_id = _add_video(db, media, settings, tmp_path)
    with db.write() as session:  # sent, as far as the row knows; Redis holds nothing
        session.execute(
            update(Job).where(Job.id == job_id).values(sent_at=utcnow() - timedelta(seconds=5))
        )
        session.commit()
    workers = Workers(db, media, settings)
    workers.start()
    try:
        _wait(lambda: _job(db, job_id).status == "done", "the ingest, sent again")
        assert _job(db, job_id).attempts == 1
    finally:
        workers.stop()
        db.dispose()


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_a_transient_failure_runs_again_after_a_back_off(
    database_url: str, settings: Settings, tmp_path: Path
) -> None:
    """The database refuses the ingest's first write (a row lock held elsewhere, and a lock
    timeout): the job goes back to ``queued`` saying why, Huey runs it again after its
    back-off, and the second run, the lock gone, finishes it."""
    admin = create_engine(database_url, isolation_level="AUTOCOMMIT")
    name = database_url.rsplit("/", 1)[1]
    with admin.connect() as connection:  # for the connections made from now on
        connection.execute(text(f"ALTER DATABASE \"{name}\" SET lock_timeout = '200ms'"))
    db, media = open_storage(settings)
    job_id = _add_video(db, media, settings, tmp_path)
    workers = Workers(db, media, settings)
    holder = create_engine(database_url).connect()  # in a transaction until rolled back
    holder.execute(text("SELECT id FROM videos FOR UPDATE"))
    workers.start()
    try:
        job = _wait(
            lambda: (j := _job(db, job_id)).error is not None and j.status == "queued" and j,
            "the first run to fail",
        )
        assert "LockNotAvailable" in job.error and job.attempts == 1
        holder.rollback()
        _wait(lambda: _job(db, job_id).status == "done", "a run after the lock")
        job = _job(db, job_id)  # the second run, or the third where the second ran too soon
        assert job.error is None and job.attempts >= 2
    finally:
        holder.close()
        holder.engine.dispose()
        workers.stop()
        db.dispose()
        admin.dispose()


def test_a_job_past_its_time_limit_fails_saying_so(settings: Settings, tmp_path: Path) -> None:
    db, media = open_storage(settings)
    job_id = _add_video(db, media, settings, tmp_path)
    workers = Workers(db, media, settings)
    workers.runner.time_limits = {"ingest": 0.0}
    workers.start()
    try:
        _wait(lambda: _job(db, job_id).status == "failed", "the ingest to fail")
        assert _job(db, job_id).error == "the job ran past its time limit of 0 s"
        with db.read() as session:
            assert session.scalars(select(Video.status)).one() == "failed"
    finally:
        workers.stop()
        db.dispose()


@pytest.mark.parametrize(
    ("args", "env", "message"),
    [
        (["--queues", "ingest,gpu"], {}, "unknown queue 'gpu'"),
        (["--concurrency", "0"], {}, "at least 1"),
        ([], {"TAPVID_QUEUE_URL": "amqp://127.0.0.1"}, "redis://HOST:PORT/DB"),
    ],
)
def test_the_worker_command_refuses_what_it_cannot_run(
    args: list[str],
    env: dict[str, str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    try:
        code = main(["worker", "--data-dir", str(tmp_path), *args])
    except SystemExit as exc:
        code, err = 2, str(exc)
    else:
        err = capsys.readouterr().err
    assert code == 2 and message in err
