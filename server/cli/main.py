"""The ``tapvid-annotator`` command line: serve, worker, users, projects, videos, the demo,
training.

Every command takes ``--data-dir`` (default ``./data``, or ``TAPVID_DATA_DIR``); other
settings come from ``TAPVID_*`` variables (``tapvid-annotator settings`` lists them).
"""

from __future__ import annotations

import argparse
import getpass
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from server.cli.datasets import add_commands as add_dataset_commands
from server.config import Settings, describe_settings, settings_markdown
from server.errors import AppError, NotFound, Unprocessable

if TYPE_CHECKING:
    from sqlalchemy.orm import Session


def _settings(args: argparse.Namespace) -> Settings:
    return Settings.from_env(data_dir=args.data_dir)


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import SERVE_NO_WORKERS, create_app, open_storage

    settings = _settings(args)
    run_workers = not getattr(args, "no_workers", False)
    processes = getattr(args, "processes", 1)
    if processes < 1:
        raise SystemExit("error: --processes must be at least 1")
    if processes > 1 and settings.sqlalchemy_url.startswith("sqlite"):
        raise SystemExit(
            "error: --processes above 1 needs PostgreSQL (TAPVID_DATABASE_URL): SQLite takes "
            "one writer at a time, so more processes would only wait on its file lock"
        )
    # Keep idle connections longer than uvicorn's 5 s: a client that saves every few seconds
    # otherwise races the server closing its connection (seen as resets under load).
    options = {"host": args.host, "port": args.port, "log_level": "warning"}
    options["timeout_keep_alive"] = 75
    if processes == 1:
        app = create_app(settings, run_workers=run_workers)
        print(f"tapvid-annotator on http://{args.host}:{args.port}/  (data in {settings.data_dir})")
        uvicorn.run(app, **options)
        return 0
    open_storage(settings)[0].dispose()  # migrate once, before the processes start
    os.environ["TAPVID_DATA_DIR"] = str(settings.data_dir.resolve())  # for the processes
    if not run_workers:
        os.environ[SERVE_NO_WORKERS] = "1"
    print(
        f"tapvid-annotator on http://{args.host}:{args.port}/  ({processes} processes, "
        f"data in {settings.data_dir})"
    )
    uvicorn.run("server.app:app_from_env", factory=True, workers=processes, **options)
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    """Run jobs of the named queues until SIGTERM or Ctrl-C; a job cut off then goes back
    to its queue (``server.jobs.worker``)."""
    import logging
    import signal
    import threading

    from server.app import open_storage
    from server.jobs.outbox import QUEUES
    from server.jobs.worker import Workers

    settings = _settings(args)
    queues = tuple(q.strip() for q in args.queues.split(",") if q.strip()) or QUEUES
    if args.concurrency is not None and args.concurrency < 1:
        raise SystemExit("error: --concurrency must be at least 1")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    logging.getLogger("huey").setLevel(logging.WARNING)
    db, media = open_storage(settings)
    workers = Workers(db, media, settings, queues=queues, concurrency=args.concurrency)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    workers.start()
    where = settings.queue_url or f"{settings.data_dir / 'queue.sqlite3'} (embedded)"
    print(f"tapvid-annotator worker: queues {', '.join(queues)} on {where}", flush=True)
    stop.wait()
    workers.stop()
    db.dispose()
    return 0


def cmd_user_add(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from server.app import open_storage
    from server.auth import Passwords
    from server.schemas.users import UserCreate
    from server.services.users import create_user

    settings = _settings(args)
    password = args.password or getpass.getpass(f"password for {args.name}: ")
    try:  # the same rules as POST /api/users
        body = UserCreate(username=args.name, password=password, role=args.role)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors(include_url=False)
        )
        raise SystemExit(f"error: {problems}") from None
    db, _ = open_storage(settings)
    with db.write() as session:
        user = create_user(
            session,
            passwords=Passwords(settings.argon2_time_cost, settings.argon2_memory_kib),
            username=body.username,
            password=body.password,
            role=body.role,
        )
    print(f"user {user.username} ({user.role}) created with id {user.id}")
    return 0


def cmd_user_set(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from server.app import open_storage
    from server.auth import Passwords
    from server.db.models import User
    from server.services.users import update_user

    settings = _settings(args)
    if args.role is None and args.active is None and not args.password:
        raise Unprocessable("nothing to change: give --role, --active, --inactive or --password")
    password = getpass.getpass(f"new password for {args.name}: ") if args.password else None
    if password is not None and len(password) < 8:
        raise Unprocessable("the password must have at least 8 characters")
    db, _ = open_storage(settings)
    with db.write() as session:
        user_id = session.scalar(select(User.id).where(User.username == args.name))
        if user_id is None:
            raise NotFound(f"no user {args.name!r}")
        user = update_user(
            session,
            passwords=Passwords(settings.argon2_time_cost, settings.argon2_memory_kib),
            user_id=user_id,
            role=args.role,
            active=args.active,
            password=password,
        )
        state = "active" if user.active else "inactive"
    print(f"user {user.username}: {user.role}, {state}" + (", new password" if password else ""))
    return 0


def cmd_project_create(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from server.app import open_storage
    from server.db.models import User
    from server.schemas.projects import ProjectCreate
    from server.services.projects import create_project

    db, _ = open_storage(_settings(args))
    data = ProjectCreate(
        name=args.name,
        description=args.description,
        max_objects=args.max_objects,
        points_per_object=args.points_per_object,
    )
    with db.write() as session:
        names = args.lead or list(
            session.scalars(select(User.username).where(User.role == "lead", User.active))
        )
        leads = [_user_id(session, name) for name in names]
        project = create_project(session, data=data, user=None, leads=tuple(leads))
    print(f"project {project.name!r} created with id {project.id}; leads: {', '.join(names)}")
    return 0


def _user_id(session: Session, name: str) -> int:
    from sqlalchemy import select

    from server.db.models import User

    user_id = session.scalar(select(User.id).where(User.username == name))
    if user_id is None:
        raise SystemExit(f"error: there is no user named {name!r}")
    return user_id


def cmd_member(args: argparse.Namespace) -> int:
    """``member add|set|remove|list --project P [NAME --role R]``, as a project's lead would."""
    from server.app import open_storage
    from server.services import members

    db, _ = open_storage(_settings(args))
    with db.write() as session:
        try:
            if args.action == "list":
                for m in members.list_members(session, project_id=args.project):
                    print(f"{m.user.username}\t{m.role}")
                return 0
            user_id = _user_id(session, args.name)
            if args.action == "add":
                members.add_member(
                    session, project_id=args.project, username=args.name, role=args.role,
                    added_by=None,
                )  # fmt: skip
            elif args.action == "set":
                members.change_role(
                    session, project_id=args.project, user_id=user_id, role=args.role
                )
            else:
                members.remove_member(session, project_id=args.project, user_id=user_id)
            session.commit()
        except AppError as exc:
            raise SystemExit(f"error: {exc.detail}") from exc
    done = "removed from" if args.action == "remove" else f"{args.role} in"
    print(f"{args.name} is {done} project {args.project}")
    return 0


def cmd_video_add(args: argparse.Namespace) -> int:
    from server.cli.run_here import add_video_file

    settings = _settings(args)
    for path in args.paths:
        add_video_file(settings, args.project, Path(path))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from server.cli.demo import DEMO_USERS, ensure_demo

    settings = _settings(args)
    ensure_demo(settings)
    print("Demo logins (user / password):")
    for name, role, password in DEMO_USERS:
        print(f"  {name:10s} {password:18s} ({role})")
    print(f"Data lives in {settings.data_dir.resolve()}; stop the server with Ctrl-C.")
    return cmd_serve(args)


def cmd_settings(args: argparse.Namespace) -> int:
    if args.markdown:
        print(settings_markdown(), end="")
        return 0
    for _, variable, default, help_text in describe_settings():
        print(f"{variable:32s} {str(default):12s} {help_text}")
    return 0


def cmd_backup(args: argparse.Namespace) -> int:
    from server.backup import backup

    backup(_settings(args), args.output, use_pg_dump=not args.no_pg_dump).show()
    return 0


def cmd_restore(args: argparse.Namespace) -> int:
    from server.backup import restore

    restore(_settings(args), args.backup).show()
    return 0


def cmd_train(argv: list[str]) -> int:
    """``tapvid-annotator train ARGS``: ``python -m model.train ARGS`` (the same arguments;
    torch is imported only for this command)."""
    from model.train import main as train_main

    return train_main(argv, prog="tapvid-annotator train")


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--data-dir",
        type=Path,
        default=Path(os.environ.get("TAPVID_DATA_DIR", "data")),
        help="folder for the database and media (default ./data or $TAPVID_DATA_DIR)",
    )
    parser = argparse.ArgumentParser(prog="tapvid-annotator", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)

    def add(name: str, func, help_text: str, parent=commands):  # noqa: ANN001, ANN202
        sub = parent.add_parser(name, parents=[common], help=help_text, description=help_text)
        sub.set_defaults(func=func)
        return sub

    for name, func, text in (
        ("serve", cmd_serve, "run the web service"),
        ("demo", cmd_demo, "create a demo project with users and a video, then serve it"),
    ):
        sub = add(name, func, text)
        sub.add_argument("--host", default="127.0.0.1")
        sub.add_argument("--port", type=int, default=8000)
        sub.add_argument(
            "--processes",
            type=int,
            default=1,
            help="serving processes (PostgreSQL only; the job workers run in one of them)",
        )
        sub.add_argument(
            "--no-workers",
            action="store_true",
            help="serve the API only; jobs run in tapvid-annotator worker processes",
        )
    sub = add("worker", cmd_worker, "run jobs (on Redis with TAPVID_QUEUE_URL: on any machine)")
    sub.add_argument(
        "--queues",
        default="",
        help="comma-separated queues to take jobs from, of ingest, flow, export, import and "
        "model (default: all of them)",
    )
    sub.add_argument(
        "--concurrency",
        type=int,
        help="job threads per queue (default TAPVID_WORKERS; the model queue runs one)",
    )

    user = commands.add_parser("user", help="manage users").add_subparsers(
        dest="action", required=True
    )
    sub = add("add", cmd_user_add, "add a user", user)
    sub.add_argument("name")
    sub.add_argument("--role", required=True, choices=["annotator", "reviewer", "lead"])
    sub.add_argument("--password", help="prompted for when omitted")
    sub = add(
        "set",
        cmd_user_set,
        "change a user's role, deactivate or reactivate them, or "
        "set a new password (deactivating or a new password ends their sessions)",
        user,
    )
    sub.add_argument("name")
    sub.add_argument("--role", choices=["annotator", "reviewer", "lead"])
    state = sub.add_mutually_exclusive_group()
    state.add_argument("--active", dest="active", action="store_const", const=True)
    state.add_argument("--inactive", dest="active", action="store_const", const=False)
    sub.add_argument("--password", action="store_true", help="prompt for a new password")

    project = commands.add_parser("project", help="manage projects").add_subparsers(
        dest="action", required=True
    )
    sub = add("create", cmd_project_create, "create a project", project)
    sub.add_argument("name")
    sub.add_argument("--description", default="")
    sub.add_argument("--max-objects", type=int, default=10, help="K objects per video")
    sub.add_argument("--points-per-object", type=int, default=3, help="M points per object")
    sub.add_argument(
        "--lead",
        action="append",
        metavar="NAME",
        help="a user who leads the project (repeatable; default: every active lead account)",
    )

    member = commands.add_parser(
        "member", help="manage who works in a project, and in which role"
    ).add_subparsers(dest="action", required=True)
    for action, text in (
        ("add", "make a user a member of a project"),
        ("set", "change a member's role in a project"),
        ("remove", "take a user out of a project"),
        ("list", "list a project's members"),
    ):
        sub = add(action, cmd_member, text, member)
        sub.add_argument("--project", type=int, required=True, help="project id")
        if action != "list":
            sub.add_argument("name")
        if action in ("add", "set"):
            sub.add_argument("--role", choices=["annotator", "reviewer", "lead"], required=True)

    video = commands.add_parser("video", help="manage videos").add_subparsers(
        dest="action", required=True
    )
    sub = add("add", cmd_video_add, "add video files or folders of numbered images", video)
    sub.add_argument("--project", type=int, required=True, help="project id")
    sub.add_argument("paths", nargs="+")

    add_dataset_commands(add)  # export, import, stats
    sub = add(
        "backup",
        cmd_backup,
        "copy the database and media into a new folder, while the server runs (on "
        "PostgreSQL the database with pg_dump when it is on PATH)",
    )
    sub.add_argument("--output", type=Path, required=True, help="a new or empty folder")
    sub.add_argument(
        "--no-pg-dump",
        action="store_true",
        help="PostgreSQL: copy the media only; dump the database yourself",
    )
    sub = add("restore", cmd_restore, "restore a backup into an empty data directory")
    sub.add_argument("backup", type=Path, help="a folder made by backup")
    commands.add_parser(  # parsed by model.train: see main()
        "train",
        add_help=False,
        help="train TAP-Net on synthetic video (the arguments of python -m model.train; "
        "tapvid-annotator train --help lists them)",
    )
    sub = add("settings", cmd_settings, "list the TAPVID_* settings with their defaults")
    sub.add_argument("--markdown", action="store_true", help="print docs/settings.md")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train"]:
        return cmd_train(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except AppError as exc:
        print(f"error: {exc.detail}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
