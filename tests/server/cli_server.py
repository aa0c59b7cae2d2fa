"""The real server as a subprocess, for tests that kill or fork it: the environment, a free
port, a lead and a project made with the CLI, start-up until ``/api/health`` answers, and a
lead's bearer headers."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

CLI = [sys.executable, "-m", "server.cli"]
LEAD, LEAD_PASSWORD = "boss", "boss-password"


def cli_env(database_url: str, **extra: str) -> dict[str, str]:
    """This process's environment for the CLI on ``database_url``, with cheap password
    hashing (and ``extra`` settings)."""
    return {
        **os.environ,
        "TAPVID_DATABASE_URL": database_url,
        "TAPVID_ARGON2_TIME_COST": "1",
        "TAPVID_ARGON2_MEMORY_KIB": "8192",
        **extra,
    }


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def add_lead_and_project(env: dict[str, str], data_dir: Path) -> None:
    """User ``LEAD`` (role lead) and project 1, "P", made with the CLI."""
    for args in (
        ["user", "add", LEAD, "--role", "lead", "--password", LEAD_PASSWORD],
        ["project", "create", "P"],
    ):
        subprocess.run(
            [*CLI, *args, "--data-dir", str(data_dir)], env=env, check=True, capture_output=True
        )


def start_server(command: list[str], env: dict[str, str], port: int) -> subprocess.Popen:
    """Run ``command`` (a ``serve`` on ``port``) until its health check answers (60 s)."""
    process = subprocess.Popen(command, env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health").status_code == 200:
                return process
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    process.kill()
    raise RuntimeError("the server did not start")


def lead_headers(url: str) -> dict[str, str]:
    token = httpx.post(
        f"{url}/api/auth/login", json={"username": LEAD, "password": LEAD_PASSWORD}
    ).json()["token"]
    return {"Authorization": f"Bearer {token}"}
