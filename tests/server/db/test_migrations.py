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


def test_downgrades_remove_second_tracks_and_keep_everything_else(
    service: LiveServer, video: dict
) -> None:
    from tests.server.api.calls import call, claim, new_track, ok
    from tests.server.api.test_double_api import A1

    first = new_track(service, "annotator", video["id"], keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{video['id']}/double"), 201)
    assert claim(service, "reviewer", "double") is not None  # makes the second track
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{video['id']}/tracks"))) == 2
    _alembic(service.db, "downgrade", "0003")
    with service.db.writer.connect() as connection:
        tracks = connection.exec_driver_sql("SELECT id FROM tracks").scalars().all()
        kinds = connection.exec_driver_sql("SELECT DISTINCT kind FROM tasks").scalars().all()
    assert tracks == [first["id"]] and "double" not in kinds
    _alembic(service.db, "downgrade", "0001")  # and no downgrade takes other rows with it
    with service.db.writer.connect() as connection:
        tracks = connection.exec_driver_sql("SELECT id FROM tracks").scalars().all()
        videos = connection.exec_driver_sql("SELECT id FROM videos").scalars().all()
    assert (tracks, videos) == ([first["id"]], [video["id"]])
    _alembic(service.db, "upgrade", "head")


def test_the_upgrade_to_members_keeps_everyone_s_access(settings: Settings) -> None:
    with LiveServer(settings) as live:
        live.seed()
        with live.client("lead") as lead:
            assert lead.post("/api/projects", json={"name": "Second"}).status_code == 201
    db = Database(settings.sqlalchemy_url)
    try:
        _alembic(db, "downgrade", "0007")  # before membership: no members table
        _alembic(db, "upgrade", "head")
    finally:
        db.dispose()
    with LiveServer(settings) as live:
        for role in ("annotator", "reviewer", "lead"):
            live.tokens[role] = live.login(role, f"{role}-password").json()["token"]
            with live.client(role) as client:
                projects = client.get("/api/projects").json()
                assert [(p["name"], p["role"]) for p in projects] == [
                    ("Test project", role),
                    ("Second", role),
                ]
