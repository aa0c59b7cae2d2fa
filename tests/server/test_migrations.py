"""Alembic migrations both ways, on SQLite and PostgreSQL: ``downgrade base`` removes every
table, ``upgrade head`` builds the schema the models describe, and the server works on it."""

from __future__ import annotations

from alembic import command
from alembic.config import Config
from sqlalchemy import inspect

from server.config import Settings
from server.db.engine import MIGRATIONS, Database
from server.db.models import Base
from tests.live import LiveServer


def _alembic(db: Database, action: str, target: str) -> None:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    with db.writer.begin() as connection:
        config.attributes["connection"] = connection
        getattr(command, action)(config, target)


def _schema(db: Database) -> dict[str, set[str]]:
    with db.writer.connect() as connection:
        found = inspect(connection)
        return {
            name: {c["name"] for c in found.get_columns(name)}
            for name in found.get_table_names()
            if name != "alembic_version"
        }


def test_downgrade_to_base_then_upgrade_head_leaves_a_working_schema(
    settings: Settings,
) -> None:
    with LiveServer(settings) as live:  # the server migrates to the head on start
        live.seed()
    db = Database(settings.sqlalchemy_url)
    try:
        models = {name: {c.name for c in t.columns} for name, t in Base.metadata.tables.items()}
        assert _schema(db) == models, "the migrations and the models disagree"
        _alembic(db, "downgrade", "base")
        assert _schema(db) == {}
        _alembic(db, "upgrade", "head")
        assert _schema(db) == models
    finally:
        db.dispose()

    with LiveServer(settings) as live:
        live.seed()  # users, logins and a project on the rebuilt schema
        with live.client("lead") as lead:
            assert lead.get("/api/projects").json()[0]["name"] == "Test project"
            board = lead.get(f"/api/projects/{live.project_id}/dashboard")
            assert board.status_code == 200, board.text
            report = lead.get(f"/api/projects/{live.project_id}/agreement")
            assert report.status_code == 200 and report.json()["videos"] == []
