"""The migrated database of the test's settings (SQLite and PostgreSQL), for service tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from server.app import open_storage
from server.config import Settings
from server.db.engine import Database


@pytest.fixture
def db(settings: Settings) -> Iterator[Database]:
    database, _ = open_storage(settings)
    yield database
    database.dispose()
