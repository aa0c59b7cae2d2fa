"""HTTP calls as a named user of a live server (``tests.live.LiveServer``), shared by the API
tests: add a member, change the project's settings, call, check a status, claim a task, make
a track."""

from __future__ import annotations

from typing import Any

import httpx

from tests.live import LiveServer

TRACK = [
    {"t": 0, "x": 10.0, "y": 10.0, "kind": "ENTER"},
    {"t": 10, "x": 20.0, "y": 20.0, "kind": "MOVE"},
    {"t": 19, "x": 30.0, "y": 30.0, "kind": "EXIT"},
]


def add_user(service: LiveServer, name: str, role: str = "reviewer") -> int:
    """A new user, member of the service's project with ``role``."""
    with service.client("lead") as lead:
        body = {"username": name, "password": f"{name}-password", "role": role}
        response = lead.post("/api/users", json=body)
        assert response.status_code == 201, response.text
    service.add_member(service.project_id, name, role)
    service.tokens[name] = service.login(name, f"{name}-password").json()["token"]
    return response.json()["id"]


def settings(service: LiveServer, **values: Any) -> None:
    with service.client("lead") as lead:
        response = lead.patch(f"/api/projects/{service.project_id}", json=values)
        assert response.status_code == 200, response.text


def call(service: LiveServer, who: str, method: str, url: str, **kw: Any) -> httpx.Response:
    with service.client(who) as client:
        return client.request(method, url, **kw)


def ok(response: httpx.Response, status: int = 200) -> Any:
    assert response.status_code == status, response.text
    return response.json() if response.content else None


def claim(service: LiveServer, who: str, kind: str) -> dict[str, Any] | None:
    response = call(service, who, "GET", "/api/tasks/next", params={"kind": kind})
    assert response.status_code in (200, 204), response.text
    return response.json() if response.status_code == 200 else None


def new_track(service: LiveServer, who: str, video_id: int, **body: Any) -> dict[str, Any]:
    body = {"keyframes": TRACK, "interpolation": "linear", **body}
    return ok(call(service, who, "POST", f"/api/videos/{video_id}/tracks", json=body), 201)
