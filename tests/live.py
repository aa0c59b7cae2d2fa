"""A real server for tests: uvicorn on a free loopback port in a thread, and HTTP helpers."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import httpx
import uvicorn

from server.app import create_app
from server.auth import Passwords
from server.config import Settings
from server.services.users import create_user

ROLES = ("annotator", "reviewer", "lead")


class LiveServer:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.app = create_app(settings)
        self._server = uvicorn.Server(
            uvicorn.Config(self.app, host="127.0.0.1", port=0, log_level="warning")
        )
        self._thread = threading.Thread(target=self._server.run, daemon=True)
        self.base_url = ""
        self.tokens: dict[str, str] = {}
        self.project_id = 0

    def __enter__(self) -> LiveServer:
        self._thread.start()
        deadline = time.monotonic() + 20
        while not self._server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError("the test server did not start")
            time.sleep(0.01)
        port = self._server.servers[0].sockets[0].getsockname()[1]
        self.base_url = f"http://127.0.0.1:{port}"
        return self

    def __exit__(self, *_: object) -> None:
        self._server.should_exit = True
        self._thread.join(20)

    @property
    def db(self):  # noqa: ANN201
        return self.app.state.tapvid.db

    def seed(self) -> None:
        """Users ``lead``, ``reviewer`` and ``annotator`` with tokens, and one project of
        which they are members with those roles."""
        passwords = Passwords(self.settings.argon2_time_cost, self.settings.argon2_memory_kib)
        with self.db.write() as session:
            for role in ROLES:
                create_user(
                    session,
                    passwords=passwords,
                    username=role,
                    password=f"{role}-password",
                    role=role,
                )
        for role in ROLES:
            self.tokens[role] = self.login(role, f"{role}-password").json()["token"]
        self.project_id = self.create_project("Test project")["id"]

    def create_project(self, name: str) -> dict[str, Any]:
        """A project made by ``lead``, with ``annotator`` and ``reviewer`` as its members in
        those roles (the team every test plays)."""
        response = self.client("lead").post("/api/projects", json={"name": name})
        assert response.status_code == 201, response.text
        for role in ("annotator", "reviewer"):
            self.add_member(response.json()["id"], role, role)
        return response.json()

    def add_member(self, project_id: int, username: str, role: str) -> None:
        """Make ``username`` a member of the project with ``role``, as its lead ``lead``."""
        response = self.client("lead").post(
            f"/api/projects/{project_id}/members", json={"username": username, "role": role}
        )
        assert response.status_code == 201, response.text

    def login(self, username: str, password: str) -> httpx.Response:
        with httpx.Client(base_url=self.base_url) as client:
            return client.post("/api/auth/login", json={"username": username, "password": password})

    def client(self, role: str | None = None, **kwargs: Any) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.tokens[role]}"} if role else {}
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=60, **kwargs)

    def upload(
        self, path: Path, role: str = "lead", project_id: int | None = None
    ) -> httpx.Response:
        with self.client(role) as client, path.open("rb") as handle:
            return client.post(
                f"/api/projects/{project_id or self.project_id}/videos",
                files={"file": (path.name, handle, "application/octet-stream")},
            )

    def wait_video(
        self, video_id: int, timeout: float = 60, field: str = "status"
    ) -> dict[str, Any]:
        """Poll until the video's ``field`` (``status``, or ``flow_status`` for its flow) is
        ``ready`` or ``failed``; return it (as ``lead``, who leads every project the tests
        make)."""
        deadline = time.monotonic() + timeout
        with self.client("lead") as client:
            while True:
                video = client.get(f"/api/videos/{video_id}").json()
                if video[field] in ("ready", "failed") or time.monotonic() > deadline:
                    return video
                time.sleep(0.05)
