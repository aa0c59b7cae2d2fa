"""Shared fixtures: a migrated database per test on SQLite and PostgreSQL, a live server, and
a real S3 server (SeaweedFS, ``tests/s3.py``) for the session, started by the first test
that takes ``s3``.

Every test that takes ``database_url`` (directly or through ``service``) runs twice: on a
fresh SQLite file and on a fresh PostgreSQL database at ``TAPVID_TEST_POSTGRES_URL``
(default: the server on 127.0.0.1:5432, database ``test``). Outside CI the PostgreSQL half
skips with a message when no server answers; in CI (``CI=true``) it fails instead.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from server.config import Settings
from tests.live import LiveServer
from tests.s3 import S3Server, seaweedfs

POSTGRES_URL = os.environ.get(
    "TAPVID_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
FAST_KDF = {"argon2_time_cost": 1, "argon2_memory_kib": 8192}


def _postgres_database() -> Iterator[str]:
    admin = create_engine(POSTGRES_URL, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as connection:
            name = f"tapvid_test_{uuid.uuid4().hex[:12]}"
            connection.execute(text(f'CREATE DATABASE "{name}"'))
    except Exception as exc:  # no server: skip outside CI, fail in CI
        admin.dispose()
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"PostgreSQL not reachable at {POSTGRES_URL} ({type(exc).__name__})")
    try:
        yield make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture(scope="session")
def s3(tmp_path_factory: pytest.TempPathFactory) -> Iterator[S3Server]:
    """SeaweedFS's S3 on loopback for the whole session (skips outside CI without it)."""
    yield from seaweedfs(tmp_path_factory.mktemp("seaweedfs"))


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'tapvid.sqlite3'}"
    else:
        yield from _postgres_database()


@pytest.fixture
def settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings.from_env(
        env={}, data_dir=tmp_path / "data", database_url=database_url, **FAST_KDF
    )


@pytest.fixture
def service(settings: Settings) -> Iterator[LiveServer]:
    """A running server on a free loopback port with users ``lead``, ``reviewer``, ``annotator``
    (passwords ``<name>-password``) and one project."""
    with LiveServer(settings) as live:
        live.seed()
        yield live
