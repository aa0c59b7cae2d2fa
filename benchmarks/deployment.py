"""A deployment on loopback for the benchmarks: a fresh PostgreSQL database, job queues of
this run alone on Redis, ``serve`` and ``worker`` processes each with a data dir of its own.

Media: by default one folder that every process names as ``TAPVID_MEDIA_DIR`` (a shared
volume); with ``media_url`` (``s3://BUCKET/PREFIX``) the processes get ``TAPVID_MEDIA_URL``
and read ``TAPVID_S3_ENDPOINT_URL`` and ``AWS_*`` from this environment, and share nothing
but PostgreSQL, Redis and the bucket. On SQLite (an empty ``database_url``) the database and
the media are in the data dir, so every process gets the same one, as on one machine.

PostgreSQL is ``TAPVID_TEST_POSTGRES_URL`` (default ``postgres@127.0.0.1:5432/test``), used
to create and drop the run's database; Redis is ``TAPVID_TEST_REDIS_URL`` (default
``127.0.0.1:6379/0``).
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import redis
from sqlalchemy import create_engine, text

CLI = [sys.executable, "-m", "server.cli"]
POSTGRES = os.environ.get(
    "TAPVID_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
REDIS = os.environ.get("TAPVID_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
LEAD, PASSWORD = "boss", "bench-password"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextmanager
def postgres_database() -> Iterator[str]:
    """The URL of a new, empty database on the ``POSTGRES`` server, dropped afterwards."""
    admin = create_engine(POSTGRES, isolation_level="AUTOCOMMIT")
    name = f"tapvid_bench_{uuid.uuid4().hex[:8]}"
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield POSTGRES.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@contextmanager
def redis_queues() -> Iterator[str]:
    """A queue name (``TAPVID_QUEUE_NAME``) of this run alone on ``REDIS``, deleted after."""
    client = redis.Redis.from_url(REDIS)
    client.ping()
    name = f"tapvid-bench-{uuid.uuid4().hex[:8]}"
    try:
        yield name
    finally:
        for key in client.scan_iter(match=f"huey.*{re.sub('[^A-Za-z0-9_]', '', name)}*"):
            client.delete(key)
        client.close()


class Deployment:
    """Processes of one deployment under ``root``: ``cli`` runs a command, ``start_api`` a
    ``serve``, ``start_workers`` ``worker`` processes; ``close`` stops them all (SIGTERM)."""

    def __init__(
        self,
        root: Path,
        *,
        database_url: str,
        queue_name: str | None = None,
        media_url: str | None = None,
        **settings: str,
    ) -> None:
        self.root = root
        self.env = {
            **os.environ,
            "TAPVID_DATABASE_URL": database_url,
            "TAPVID_ARGON2_TIME_COST": "1",
            "TAPVID_ARGON2_MEMORY_KIB": "8192",
            **{f"TAPVID_{k.upper()}": v for k, v in settings.items()},
        }
        if queue_name is not None:
            self.env |= {"TAPVID_QUEUE_URL": REDIS, "TAPVID_QUEUE_NAME": queue_name}
        self.sqlite = not database_url
        if media_url:
            self.env["TAPVID_MEDIA_URL"] = media_url
        elif not self.sqlite:
            self.env["TAPVID_MEDIA_DIR"] = str(root / "shared-media")
        self.processes: list[subprocess.Popen] = []
        self._dirs = 0

    def data_dir(self) -> Path:
        """A new data dir, so that no two processes share one (SQLite: the one data dir)."""
        if self.sqlite:
            (self.root / "data").mkdir(exist_ok=True)
            return self.root / "data"
        self._dirs += 1
        path = self.root / f"data-{self._dirs}"
        path.mkdir(parents=True)
        return path

    def cli(self, *args: str, data_dir: Path | None = None) -> None:
        where = str(data_dir or self.data_dir())
        subprocess.run(
            [*CLI, *args, "--data-dir", where], env=self.env, check=True, capture_output=True
        )

    def start_api(self, *, processes: int = 1, no_workers: bool = True) -> str:
        """``serve`` on a free port until ``/api/health`` answers; its base URL."""
        port = free_port()
        command = [*CLI, "serve", "--port", str(port), "--processes", str(processes)]
        command += ["--no-workers"] if no_workers else []
        self._start([*command, "--data-dir", str(self.data_dir())])
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{url}/api/health").status_code == 200:
                    return url
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise RuntimeError("the API did not start")

    def start_workers(self, n: int, *, queues: str, concurrency: int) -> None:
        """``n`` worker processes, each returning once it has said it runs jobs."""
        for _ in range(n):
            command = [*CLI, "worker", "--queues", queues, "--concurrency", str(concurrency)]
            process = self._start([*command, "--data-dir", str(self.data_dir())])
            line = process.stdout.readline() if process.stdout else ""
            if not line.startswith("tapvid-annotator worker:"):
                raise RuntimeError(f"a worker did not start: {line!r}, see {self.root}/logs")

    def pids(self, command: str) -> list[int]:
        """Process ids of the running ``serve`` or ``worker`` processes started here."""
        return [p.pid for p in self.processes if p.args[3] == command and p.poll() is None]

    def _start(self, command: list[str]) -> subprocess.Popen:
        """``command`` with its stdout piped (read by the caller) and stderr to a log file."""
        logs = self.root / "logs"
        logs.mkdir(exist_ok=True)
        with (logs / f"{len(self.processes)}-{command[3]}.log").open("wb") as log:
            process = subprocess.Popen(
                command, env=self.env, stdout=subprocess.PIPE, stderr=log, text=True
            )
        self.processes.append(process)
        return process

    def close(self) -> None:
        for process in self.processes:
            process.terminate()
        for process in self.processes:
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                process.kill()
        self.processes.clear()


def process_cpu(roots: list[int]) -> dict[int, float]:
    """CPU seconds (user + system) used so far by each of ``roots`` and their descendants,
    per process id (Linux ``/proc``; a process gone meanwhile is left out)."""
    parents: dict[int, int] = {}
    used: dict[int, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(stat.parent.name)
        parents[pid] = int(fields[1])
        used[pid] = (int(fields[11]) + int(fields[12])) / tick
    tree, frontier = set(), set(roots) & set(used)
    while frontier:
        tree |= frontier
        frontier = {pid for pid, parent in parents.items() if parent in frontier} - tree
    return {pid: used[pid] for pid in tree}


def cpu_between(before: dict[int, float], after: dict[int, float]) -> float:
    """CPU seconds used between two ``process_cpu`` readings."""
    return sum(seconds - before.get(pid, 0.0) for pid, seconds in after.items())


def postgres_backends(database_url: str) -> list[int]:
    """Process ids of the PostgreSQL backends connected to ``database_url``'s database now."""
    engine = create_engine(POSTGRES)
    try:
        with engine.connect() as connection:
            return list(
                connection.execute(
                    text("SELECT pid FROM pg_stat_activity WHERE datname = :name"),
                    {"name": database_url.rsplit("/", 1)[1]},
                ).scalars()
            )
    finally:
        engine.dispose()


def lead_headers(url: str) -> dict[str, str]:
    token = httpx.post(
        f"{url}/api/auth/login", json={"username": LEAD, "password": PASSWORD}
    ).json()["token"]
    return {"Authorization": f"Bearer {token}"}


def load_average() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())
