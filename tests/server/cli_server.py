"""The real server as a subprocess, for tests that kill or fork it: the environment, a free
port, a lead and a project made with the CLI, start-up until ``/api/health`` answers, a
lead's bearer headers, and uploading and polling a video over HTTP."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import httpx

CLI = [sys.executable, "-m", "server.cli"]
LEAD, LEAD_PASSWORD = "boss", "boss-password"
T = TypeVar("T")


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


def upload_video(url: str, headers: dict[str, str], path: Path) -> int:
    """Upload ``path`` into project 1 (202); its video id."""
    with path.open("rb") as handle:
        response = httpx.post(
            f"{url}/api/projects/1/videos",
            headers=headers,
            files={"file": (path.name, handle)},
            timeout=60,
        )
    assert response.status_code == 202, response.text
    return response.json()["id"]


def video_state(url: str, headers: dict[str, str], video_id: int) -> dict[str, Any]:
    return httpx.get(f"{url}/api/videos/{video_id}", headers=headers).json()


def until(condition: Callable[[], T], what: str, timeout: float = 90) -> T:
    """Poll ``condition`` until it returns something true, and return that."""
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)
    return value


def stop_processes(processes: list[subprocess.Popen]) -> None:
    """SIGTERM every process still running, then wait for each (30 s) and kill what is left."""
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    for process in processes:
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            process.kill()
