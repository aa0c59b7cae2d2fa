"""Backups: ``tapvid-annotator backup --output DIR`` and ``restore DIR``, taken while serving.

A backup is a folder::

    manifest.json       written last: format, when, the tool's version, the schema's Alembic
                        revision, the database's kind, counts, media size, warnings
    tapvid.sqlite3      SQLite: a snapshot taken with SQLite's online backup API
    database.pgdump     PostgreSQL: ``pg_dump --format=custom``, when pg_dump is on PATH
    media/videos/<id>/  sources, frames and flow stores,
    media/exports/<id>/ export files, media/imports/<id>/ datasets still being imported

``uploads/`` (files being received) is never copied, nor is anything of the media store
that the database snapshot does not name: the snapshot decides what is copied.

**Why the database first, then the media.** Every file the database calls complete was
written before the commit that says so: a video's frames before it turns ``ready``
(``server.jobs.media_jobs.run_ingest``), a flow store before ``flow_status`` turns ``ready``
(and the store itself is marked complete last), an export's file before its job is
``done``, an import's frames before its videos exist. Once complete, none of them changes
again. So a snapshot followed by a copy finds, for everything the snapshot calls complete,
the finished files. The other order would not: media copied first and the database after
could name a video that became ready, or an export that finished, between the two, whose
files were never copied. What the snapshot has in progress (a video being decoded, flow or
an export being computed, an import not yet stored) is copied as far as it got; its job is
still ``queued`` or ``running`` in the snapshot, and after a restore the server runs it
again from the start, as after a crash (each of those jobs clears what an earlier attempt
left). Files the snapshot does not know about are left out, so a restored store holds no
folder that a new video, export or import would reuse by id.

What could still take files away is a deletion after the snapshot: a video deleted, an
export deleted or retired by retention, an import finishing (its uploaded dataset goes).
Each removes its files only after the commit that says so. So after the copy the live
database is asked again, and when one of the snapshot's videos (matched by id and creation
time: SQLite may give a deleted id again), exports or imports has gone that way meanwhile,
the backup is taken again (snapshot and copy; files already copied and unchanged are
kept), up to ``MAX_ROUNDS`` times. When none has, no such removal had started when the copy
ended, so the copy holds every file the snapshot needs. (A failing ingest removes its files
just before its commit, which the check also looks for; that is a video the snapshot has
as not ready yet, whose ingest, run again after a restore, fails too.) Last, the copy is
checked against the snapshot (every frame of every ready video, complete flow stores,
finished exports' files): what is missing there was missing from the live store too, and
is a warning, in the manifest and on stderr.

SQLite's backup API copies the database in one step, which in WAL mode holds a read
snapshot and blocks no writer, so the server keeps saving meanwhile. On PostgreSQL the
references are read in a ``REPEATABLE READ`` transaction whose snapshot is exported to
``pg_dump --snapshot``, so the dump and the media copy see the same state. Without pg_dump
(not on PATH, or ``--no-pg-dump``) the backup holds the media only, and the operator dumps
the database (docs/team.md, "Backups").

With media on S3 (``TAPVID_MEDIA_URL``) both refuse, saying so: the bucket is backed up with
the storage's own tools and the database with pg_dump, the database first for the reason
above (docs/team.md, "Media on S3").

``restore`` fills an empty data directory (and an empty database) from a backup: it
refuses a non-empty one, as it would otherwise mix two states. It checks the manifest,
puts the database back (copies the SQLite file; on PostgreSQL runs pg_restore into an
empty database, or uses the one the operator restored), migrates it to this version's
schema, then copies the media that the restored database names and checks them.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, func, inspect, select, text
from sqlalchemy.engine import make_url
from sqlalchemy.pool import NullPool

from server.config import Settings
from server.db.engine import MIGRATIONS, Database
from server.db.models import Export, Import, Job, Project, Track, TrackRevision, User, Video
from server.errors import AppError

FORMAT = "tapvid-annotator-backup"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
SQLITE_FILE = "tapvid.sqlite3"
PG_DUMP_FILE = "database.pgdump"
MEDIA = "media"
MAX_ROUNDS = 5
MEDIA_KINDS = ("videos", "exports", "imports")  # what is copied; never uploads/


class BackupError(AppError):
    """A backup or restore that cannot be done; the message says why and what to do."""

    status = 409


@dataclass
class Report:
    """What a backup or restore did: ``lines`` for stdout, ``warnings`` for stderr."""

    manifest: dict[str, Any]
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def show(self) -> None:
        for line in self.lines:
            print(line)
        for warning in self.warnings:
            print(f"warning: {warning}", file=sys.stderr)


@dataclass
class _Refs:
    """What a database names in the media store."""

    # id -> (status, flow_status, n_frames, frame_ext, created_at)
    videos: dict[int, tuple[str, str, int | None, str, datetime]] = field(default_factory=dict)
    exports: dict[int, str] = field(default_factory=dict)  # finished, file kept: id -> filename
    imports: set[int] = field(default_factory=set)  # not stored yet: the dataset is needed

    def folders(self) -> set[tuple[str, str]]:
        return (
            {("videos", str(i)) for i in self.videos}
            | {("exports", str(i)) for i in self.exports}
            | {("imports", str(i)) for i in self.imports}
        )


# --- reading a database -----------------------------------------------------------------------


def _references(connection: Connection) -> _Refs:
    refs = _Refs()
    rows = connection.execute(
        select(
            Video.id,
            Video.status,
            Video.flow_status,
            Video.n_frames,
            Video.frame_ext,
            Video.created_at,
        )
    )
    for video_id, status, flow_status, n_frames, frame_ext, created_at in rows:
        refs.videos[video_id] = (status, flow_status, n_frames, frame_ext, created_at)
    rows = connection.execute(
        select(Export.id, Export.filename, Export.removed_at, Job.status).outerjoin(
            Job, Export.job_id == Job.id
        )
    )
    for export_id, filename, removed_at, job_status in rows:
        if removed_at is None and job_status == "done":
            refs.exports[export_id] = filename
    rows = connection.execute(
        select(Import.id, Import.summary, Job.status).outerjoin(Job, Import.job_id == Job.id)
    )
    for import_id, summary, job_status in rows:
        if summary is None and job_status in ("queued", "running"):
            refs.imports.add(import_id)
    return refs


def _counts(connection: Connection) -> dict[str, int]:
    tables = {
        "users": User,
        "projects": Project,
        "videos": Video,
        "tracks": Track,
        "track_revisions": TrackRevision,
        "exports": Export,
        "imports": Import,
    }
    return {
        name: int(connection.scalar(select(func.count()).select_from(model)) or 0)
        for name, model in tables.items()
    }


def _revision(connection: Connection, where: str) -> str:
    if not inspect(connection).has_table("alembic_version"):
        raise BackupError(f"{where} is not a tapvid-annotator database (no alembic_version)")
    revision = connection.scalar(text("SELECT version_num FROM alembic_version"))
    if revision is None:
        raise BackupError(f"{where} is not a tapvid-annotator database (no schema revision)")
    return str(revision)


def _migrations() -> tuple[str, set[str]]:
    """This version's newest schema revision and every revision it knows."""
    from alembic.script import ScriptDirectory

    script = ScriptDirectory(str(MIGRATIONS))
    head = script.get_current_head()
    assert head is not None
    return head, {rev.revision for rev in script.walk_revisions()}


def _changed_meanwhile(connection: Connection, snapshot: _Refs) -> list[str]:
    """What of ``snapshot`` was deleted, or may have lost files, since it was taken."""
    live = _references(connection)
    changed = []
    for video_id, (status, *_, created_at) in snapshot.videos.items():
        now = live.videos.get(video_id)
        if now is None or now[-1] != created_at:  # gone (and its id maybe taken again)
            changed.append(f"video {video_id} was deleted")
        elif status != "failed" and now[0] == "failed":
            changed.append(f"the ingest of video {video_id} failed")
    changed += [f"export {i}'s file was deleted" for i in snapshot.exports if i not in live.exports]
    changed += [f"import {i} finished" for i in snapshot.imports if i not in live.imports]
    return changed


def _check_media(refs: _Refs, root: Path) -> list[str]:
    """What ``refs`` needs that is not under the media folder ``root``."""
    from opticalflow.store import FlowStore

    missing = []
    for video_id, (status, flow_status, n_frames, ext, _) in sorted(refs.videos.items()):
        folder = root / "videos" / str(video_id)
        if status in ("queued", "processing") and not any(folder.glob("source*")):
            missing.append(f"video {video_id} ({status}): its uploaded file is missing")
        if status != "ready" or n_frames is None:
            continue
        lost = [t for t in range(n_frames) if not (folder / "frames" / f"{t:06d}.{ext}").is_file()]
        if lost:
            missing.append(f"video {video_id}: {len(lost)} of {n_frames} frames are missing")
        if flow_status == "ready" and n_frames > 1:
            try:
                FlowStore.open(folder / "flow.zarr")
            except Exception as exc:  # noqa: BLE001 - any reason it does not open is the news
                missing.append(f"video {video_id}: its flow store does not open ({exc})")
    for export_id, filename in sorted(refs.exports.items()):
        if not (root / "exports" / str(export_id) / filename).is_file():
            missing.append(f"export {export_id}: its file {filename} is missing")
    for import_id in sorted(refs.imports):
        if not (root / "imports" / str(import_id)).is_dir():
            missing.append(f"import {import_id}: its uploaded dataset is missing")
    return missing


# --- copying files ----------------------------------------------------------------------------


def _mirror(source: Path, target: Path) -> None:
    """Make ``target`` a copy of the folder ``source``: copy files that are new or changed
    (size or modification time), remove what ``source`` no longer has. Files that vanish
    while it runs are skipped (the caller's check of the database says whether that matters).
    """
    seen: set[Path] = set()
    for folder, dirs, files in os.walk(source):
        relative = Path(folder).relative_to(source)
        (target / relative).mkdir(parents=True, exist_ok=True)
        seen.add(relative)
        seen.update(relative / name for name in dirs)
        for name in files:
            seen.add(relative / name)
            src, dst = Path(folder) / name, target / relative / name
            try:
                stat = src.stat()
                if dst.is_file():
                    have = dst.stat()
                    if (have.st_size, have.st_mtime_ns) == (stat.st_size, stat.st_mtime_ns):
                        continue
                shutil.copy2(src, dst)
            except FileNotFoundError:
                seen.discard(relative / name)
    for folder, dirs, files in os.walk(target, topdown=False):
        relative = Path(folder).relative_to(target)
        for name in files:
            if relative / name not in seen:
                (Path(folder) / name).unlink()
        for name in dirs:
            if relative / name not in seen:
                shutil.rmtree(Path(folder) / name)


def _copy_media(source: Path, target: Path, refs: _Refs) -> None:
    """Copy the folders that ``refs`` names from one media root to another; remove from
    ``target`` any other folder of theirs kinds."""
    wanted = refs.folders()
    for kind in MEDIA_KINDS:
        (target / kind).mkdir(parents=True, exist_ok=True)
        for child in (target / kind).iterdir():
            if (kind, child.name) not in wanted:
                shutil.rmtree(child) if child.is_dir() else child.unlink()
    for kind, name in sorted(wanted):
        src, dst = source / kind / name, target / kind / name
        if src.is_dir():
            _mirror(src, dst)
        elif dst.exists():
            shutil.rmtree(dst)


def _size(root: Path) -> tuple[int, int]:
    files = [path for path in root.rglob("*") if path.is_file()]
    return len(files), sum(path.stat().st_size for path in files)


# --- the database's kind and place ------------------------------------------------------------


def _kind(url: str) -> str:
    if url.startswith("sqlite"):
        return "sqlite"
    if url.startswith("postgresql"):
        return "postgresql"
    raise BackupError(f"backups support SQLite and PostgreSQL, not {make_url(url).drivername}")


def _sqlite_path(url: str) -> Path:
    database = make_url(url).database
    if not database or database == ":memory:":
        raise BackupError(f"{url} is not a SQLite file")
    return Path(database)


def _libpq(url: str) -> tuple[str, dict[str, str]]:
    """The libpq URI of a SQLAlchemy PostgreSQL URL for pg_dump and pg_restore, and the
    environment that carries its password (kept off the command line)."""
    parsed = make_url(url)
    env = dict(os.environ)
    if parsed.password is not None:
        env["PGPASSWORD"] = str(parsed.password)
    uri = parsed.set(drivername="postgresql", password=None)
    return uri.render_as_string(hide_password=False), env


def _run_tool(command: list[str], env: dict[str, str], what: str) -> None:
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise BackupError(f"{command[0]} failed ({what}): {result.stderr.strip()}")


def _tool_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tapvid-annotator")
    except PackageNotFoundError:
        return "unknown"


# --- backup -----------------------------------------------------------------------------------


def _prepare_output(output: Path, media_root: Path) -> bool:
    """Refuse an output that exists and is not an empty folder, or lies in the media store;
    return whether the folder has to be made."""
    if output.exists() and not output.is_dir():
        raise BackupError(f"{output} exists and is not a folder; name a new or empty folder")
    if output.is_dir() and any(output.iterdir()):
        raise BackupError(f"{output} is not empty; back up into a new or empty folder")
    if output.resolve().is_relative_to(media_root.resolve()):
        raise BackupError(f"{output} is inside the media store {media_root}; name another folder")
    return not output.exists()


def _sqlite_snapshot(live: sqlite3.Connection, target: Path) -> None:
    """Copy the live database into ``target`` in one step of SQLite's backup API (a read
    snapshot: writers go on meanwhile), as a self-contained file (no WAL), and check it."""
    partial = target.with_name(target.name + ".partial")
    partial.unlink(missing_ok=True)
    copy = sqlite3.connect(partial)
    try:
        live.backup(copy)
        copy.execute("PRAGMA journal_mode=DELETE")
        result = [row[0] for row in copy.execute("PRAGMA integrity_check")]
    finally:
        copy.close()
    if result != ["ok"]:
        partial.unlink()
        raise BackupError(f"the copy of the database fails SQLite's integrity check: {result[:5]}")
    os.replace(partial, target)


def backup(settings: Settings, output: Path, *, use_pg_dump: bool = True) -> Report:
    """Back up the database and media store that ``settings`` name into the new or empty
    folder ``output``, while the server runs (see the module docstring)."""
    _refuse_object_storage(settings, "backup")
    url = settings.sqlalchemy_url
    kind = _kind(url)
    head, _ = _migrations()
    media_root = settings.media_root
    make_folder = _prepare_output(output, media_root)
    live_sqlite: sqlite3.Connection | None = None
    if kind == "sqlite":
        path = _sqlite_path(url)
        if not path.is_file():
            raise BackupError(f"no database at {path}: nothing to back up (check --data-dir)")
        live_sqlite = sqlite3.connect(f"{path.resolve().as_uri()}?mode=rw", uri=True, timeout=60)
    engine = create_engine(url, poolclass=NullPool)
    pg_dump = shutil.which("pg_dump") if kind == "postgresql" and use_pg_dump else None
    report = Report(manifest={})
    try:
        with engine.connect() as connection:
            revision = _revision(connection, "the database")
        if revision != head:
            raise BackupError(
                f"the database is at schema revision {revision}, this version's is {head}: "
                "start this version's server once (it migrates the database), then back up"
            )
        if make_folder:
            output.mkdir(parents=True)
        try:
            refs, counts, rounds = _backup_rounds(
                settings, output, engine, live_sqlite, pg_dump, report
            )
            report.warnings += _check_media(refs, output / MEDIA)
            files, size = _size(output / MEDIA)
            if kind == "sqlite":
                database: dict[str, Any] = {"kind": kind, "file": SQLITE_FILE}
            else:
                database = {"kind": kind, "file": PG_DUMP_FILE if pg_dump else None}
            report.manifest = {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
                "tool_version": _tool_version(),
                "alembic_revision": revision,
                "database": database,
                "counts": counts,
                "media": {"folder": MEDIA, "files": files, "bytes": size},
                "rounds": rounds,
                "warnings": report.warnings,
            }
            partial = output / (MANIFEST + ".partial")
            partial.write_text(json.dumps(report.manifest, indent=2) + "\n")
            os.replace(partial, output / MANIFEST)
        except BaseException:
            shutil.rmtree(output) if make_folder else _empty(output)
            raise
    finally:
        engine.dispose()
        if live_sqlite is not None:
            live_sqlite.close()
    report.lines.append(
        f"backed up {counts['videos']} videos and {counts['tracks']} tracks "
        f"({files} media files, {size / 2**20:.1f} MiB) into {output}"
    )
    if kind == "postgresql" and not pg_dump:
        report.lines.append(
            "the PostgreSQL database is NOT in this backup ("
            + ("--no-pg-dump" if not use_pg_dump else "pg_dump is not on PATH")
            + "): dump it yourself with `pg_dump --format=custom --file=FILE URL`, just "
            "before each backup, and keep FILE with this folder (docs/team.md, 'Backups')"
        )
    return report


def _empty(folder: Path) -> None:
    for child in folder.iterdir():
        shutil.rmtree(child) if child.is_dir() else child.unlink()


def _backup_rounds(
    settings: Settings,
    output: Path,
    engine: Engine,
    live_sqlite: sqlite3.Connection | None,
    pg_dump: str | None,
    report: Report,
) -> tuple[_Refs, dict[str, int], int]:
    """Snapshot, copy, ask again; until nothing the snapshot names changed meanwhile."""
    for attempt in range(1, MAX_ROUNDS + 1):
        if live_sqlite is not None:
            _sqlite_snapshot(live_sqlite, output / SQLITE_FILE)
            snapshot = create_engine(f"sqlite:///{output / SQLITE_FILE}", poolclass=NullPool)
            try:
                with snapshot.connect() as connection:
                    refs, counts = _references(connection), _counts(connection)
            finally:
                snapshot.dispose()
        else:
            with engine.connect() as connection:
                repeatable = connection.execution_options(isolation_level="REPEATABLE READ")
                with repeatable.begin():
                    exported = repeatable.scalar(text("SELECT pg_export_snapshot()"))
                    refs, counts = _references(repeatable), _counts(repeatable)
                    if pg_dump:
                        uri, env = _libpq(settings.sqlalchemy_url)
                        command = [pg_dump, "--format=custom", f"--snapshot={exported}"]
                        command += [f"--file={output / PG_DUMP_FILE}", f"--dbname={uri}"]
                        _run_tool(command, env, "the database was not backed up")
        _copy_media(settings.media_root, output / MEDIA, refs)
        with engine.connect() as connection:
            changed = _changed_meanwhile(connection, refs)
        if not changed:
            return refs, counts, attempt
        report.lines.append(f"round {attempt}: {'; '.join(changed)} meanwhile: taking it again")
    raise BackupError(
        f"the data kept changing under the backup ({MAX_ROUNDS} rounds; last: "
        f"{'; '.join(changed)}); run it again when fewer videos or exports are being deleted"
    )


# --- restore ----------------------------------------------------------------------------------


def read_manifest(source: Path) -> dict[str, Any]:
    """The manifest of the backup folder ``source``, checked to be one this version reads."""
    if not source.is_dir():
        raise BackupError(f"{source} is not a folder; name a folder made by `backup`")
    path = source / MANIFEST
    if not path.is_file():
        raise BackupError(
            f"{source} is not a tapvid-annotator backup (it has no {MANIFEST}; a backup "
            "that did not finish has none either)"
        )
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BackupError(f"{path} cannot be read as JSON: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise BackupError(f"{source} is not a tapvid-annotator backup ({MANIFEST} says otherwise)")
    version = manifest.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise BackupError(
            f"{source} is a backup of format {version!r}; this version reads format "
            f"{FORMAT_VERSION} and older: restore it with the version that made it "
            f"({manifest.get('tool_version')})"
        )
    _, known = _migrations()
    if manifest.get("alembic_revision") not in known:
        raise BackupError(
            f"{source} has schema revision {manifest.get('alembic_revision')!r}, which this "
            f"version does not know: restore it with the version that made it "
            f"({manifest.get('tool_version')})"
        )
    database = manifest.get("database")
    if not isinstance(database, dict) or database.get("kind") not in ("sqlite", "postgresql"):
        raise BackupError(f"{path} does not say which database the backup holds")
    return manifest


def _refuse_unless_empty(folder: Path, what: str) -> None:
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise BackupError(
            f"the {what} {folder} is not empty: restore into a new data directory (or move "
            "this one away first); restore never overwrites"
        )


def _refuse_object_storage(settings: Settings, what: str) -> None:
    """Backups copy a media folder: with media on S3 (``TAPVID_MEDIA_URL``) the bucket is
    backed up with the storage's own tools, and the database with pg_dump."""
    if settings.media_url:
        raise BackupError(
            f"{what} copies the media folder, and the media are in object storage "
            f"(TAPVID_MEDIA_URL={settings.media_url}): back up the database with pg_dump and "
            "the bucket with the storage's own tools (versioning or replication, or "
            "'aws s3 sync'), the database first; see docs/team.md, \"Media on S3\""
        )


def restore(settings: Settings, source: Path) -> Report:
    """Restore the backup folder ``source`` into the empty data directory (and, on
    PostgreSQL, the empty database) that ``settings`` name."""
    _refuse_object_storage(settings, "restore")
    manifest = read_manifest(source)
    url = settings.sqlalchemy_url
    kind = _kind(url)
    database = manifest["database"]
    if database["kind"] != kind:
        hint = (
            "set TAPVID_DATABASE_URL to a PostgreSQL database"
            if kind == "sqlite"
            else "unset TAPVID_DATABASE_URL (or name a SQLite file in it)"
        )
        raise BackupError(
            f"{source} holds a {database['kind']} database, and the target is {kind}: {hint}"
        )
    _refuse_unless_empty(settings.data_dir, "data directory")
    _refuse_unless_empty(settings.media_root, "media folder")
    created: list[Path] = []
    report = Report(manifest=manifest)
    try:
        if kind == "sqlite":
            _restore_sqlite(source / str(database.get("file")), _sqlite_path(url), created)
        else:
            _restore_postgresql(url, source, database.get("file"), report)
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        created.append(settings.data_dir)
        db = Database(url)
        try:
            db.migrate()
            with db.reader.connect() as connection:
                refs, counts = _references(connection), _counts(connection)
        finally:
            db.dispose()
        created.append(settings.media_root)
        _copy_media(source / MEDIA, settings.media_root, refs)
        (settings.media_root / "uploads").mkdir(exist_ok=True)
    except BaseException:
        for path in reversed(created):
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        raise
    report.warnings += _check_media(refs, settings.media_root)
    head, _ = _migrations()
    migrated = "" if manifest["alembic_revision"] == head else f", migrated to {head}"
    report.lines.append(
        f"restored {counts['videos']} videos and {counts['tracks']} tracks from {source} "
        f"(made {manifest.get('created_at')} at schema {manifest['alembic_revision']}"
        f"{migrated}) into {settings.data_dir}"
    )
    return report


def _restore_sqlite(backup_file: Path, target: Path, created: list[Path]) -> None:
    if not backup_file.is_file():
        raise BackupError(f"the backup's database file {backup_file} is missing")
    for path in (target, target.with_name(target.name + "-wal")):
        if path.exists():
            raise BackupError(
                f"a database already exists at {path}: restore into a new place (or move it "
                "away first); restore never overwrites"
            )
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(target.name + ".partial")
    created.append(partial)
    shutil.copyfile(backup_file, partial)
    copy = sqlite3.connect(partial)
    try:
        result = [row[0] for row in copy.execute("PRAGMA integrity_check")]
    finally:
        copy.close()
    if result != ["ok"]:
        raise BackupError(f"the backup's database fails SQLite's integrity check: {result[:5]}")
    os.replace(partial, target)
    created.append(target)


def _restore_postgresql(url: str, source: Path, dump: str | None, report: Report) -> None:
    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:
            tables = inspect(connection).get_table_names()
            revision = _revision(connection, "the database") if tables and not dump else None
    finally:
        engine.dispose()
    if dump is None:
        if revision is None:
            raise BackupError(
                "this backup holds the media only: restore the database first with "
                "`pg_restore --no-owner --dbname=URL DUMP` (docs/team.md, 'Backups'), then run "
                "restore again"
            )
        report.lines.append(f"using the database already restored (schema {revision})")
        return
    if tables:
        raise BackupError(
            "the database is not empty: restore into a new, empty database (createdb NAME, "
            "then TAPVID_DATABASE_URL=postgresql+psycopg://.../NAME)"
        )
    pg_restore = shutil.which("pg_restore")
    if pg_restore is None:
        raise BackupError(
            "pg_restore is not on PATH: install the PostgreSQL client tools (of the server's "
            f"major version) to restore {source / dump}"
        )
    uri, env = _libpq(url)
    command = [pg_restore, "--no-owner", "--no-privileges", "--exit-on-error"]
    command += ["--single-transaction", f"--dbname={uri}", str(source / dump)]
    _run_tool(command, env, "nothing was restored")
