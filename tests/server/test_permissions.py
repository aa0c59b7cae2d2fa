"""The permission matrix: every endpoint in the OpenAPI document x every role + anonymous.

A new endpoint must be added to ``MATRIX`` (the test fails otherwise), so none ships
without an explicit decision about who may call it.
"""

from __future__ import annotations

from tests.live import LiveServer

ANY, LEAD, PUBLIC = "annotator", "lead", None
MATRIX: dict[tuple[str, str], str | None] = {
    ("GET", "/api/health"): PUBLIC,
    ("POST", "/api/auth/login"): PUBLIC,
    ("POST", "/api/auth/logout"): ANY,
    ("GET", "/api/me"): ANY,
    ("POST", "/api/users"): LEAD,
    ("GET", "/api/users"): LEAD,
    ("PATCH", "/api/users/{user_id}"): LEAD,
    ("POST", "/api/projects"): LEAD,
    ("GET", "/api/projects"): ANY,
    ("GET", "/api/projects/{project_id}"): ANY,
    ("POST", "/api/projects/{project_id}/videos"): LEAD,
    ("GET", "/api/projects/{project_id}/videos"): ANY,
    ("GET", "/api/videos/{video_id}"): ANY,
    ("DELETE", "/api/videos/{video_id}"): LEAD,
    ("GET", "/api/videos/{video_id}/frames/{t}"): ANY,
    ("POST", "/api/videos/{video_id}/objects"): ANY,
    ("GET", "/api/videos/{video_id}/objects"): ANY,
    ("PUT", "/api/objects/{object_id}"): ANY,
    ("POST", "/api/videos/{video_id}/tracks"): ANY,
    ("GET", "/api/videos/{video_id}/tracks"): ANY,
    ("GET", "/api/tracks/{track_id}"): ANY,
    ("PUT", "/api/tracks/{track_id}"): ANY,
    ("GET", "/api/tracks/{track_id}/revisions"): ANY,
    ("POST", "/api/videos/{video_id}/interpolate"): ANY,
    ("POST", "/api/projects/{project_id}/exports"): LEAD,
    ("GET", "/api/projects/{project_id}/exports"): LEAD,
    ("GET", "/api/exports/{export_id}"): LEAD,
    ("DELETE", "/api/exports/{export_id}"): LEAD,
    ("GET", "/api/exports/{export_id}/download"): LEAD,
    ("POST", "/api/exports/{export_id}/link"): LEAD,
    ("POST", "/api/projects/{project_id}/imports"): LEAD,
    ("GET", "/api/imports/{import_id}"): LEAD,
    ("GET", "/api/projects/{project_id}/stats"): LEAD,
    ("GET", "/api/projects/{project_id}/stats/plot"): LEAD,
    ("PATCH", "/api/projects/{project_id}"): LEAD,
    ("GET", "/api/tasks/next"): ANY,
    ("GET", "/api/tasks/{task_id}"): ANY,
    ("POST", "/api/tasks/{task_id}/heartbeat"): ANY,
    ("POST", "/api/tasks/{task_id}/release"): ANY,
    ("POST", "/api/tasks/{task_id}/complete"): ANY,
    ("POST", "/api/tasks/{task_id}/assign"): LEAD,
    ("GET", "/api/projects/{project_id}/tasks"): LEAD,
    ("POST", "/api/tracks/{track_id}/submit"): ANY,
    ("POST", "/api/tracks/{track_id}/review"): "reviewer",
    ("GET", "/api/tracks/{track_id}/rounds"): ANY,
    ("POST", "/api/tracks/{track_id}/comments"): ANY,
    ("GET", "/api/tracks/{track_id}/comments"): ANY,
    ("GET", "/api/projects/{project_id}/dashboard"): LEAD,
    ("GET", "/api/projects/{project_id}/dashboard.csv"): LEAD,
    ("POST", "/api/videos/{video_id}/prelabels"): ANY,
    ("GET", "/api/jobs/{job_id}"): ANY,
    ("GET", "/api/videos/{video_id}/suggestions"): ANY,
    ("POST", "/api/suggestions/{suggestion_id}/accept"): ANY,
    ("GET", "/api/tracks/{track_id}/score"): ANY,
    ("POST", "/api/videos/{video_id}/double"): LEAD,
    ("DELETE", "/api/videos/{video_id}/double"): LEAD,
    ("GET", "/api/projects/{project_id}/agreement"): LEAD,
}
RANK = {"annotator": 0, "reviewer": 1, "lead": 2}


def test_every_endpoint_checks_authentication_and_role(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        track = client.post(
            f"/api/videos/{video['id']}/tracks",
            json={"keyframes": [{"t": 0, "x": 1, "y": 1, "kind": "ENTER"}]},
        ).json()
        obj = client.post(f"/api/videos/{video['id']}/objects", json={"label": "a"}).json()
        spec = client.get("/openapi.json").json()
    ids = {
        "project_id": service.project_id,
        "video_id": video["id"],
        "t": 0,
        "track_id": track["id"],
        "object_id": obj["id"],
        "export_id": 0,  # none exists: a lead gets 404, the others still 401/403
        "import_id": 0,
        "task_id": 0,  # none exists: 404 for those allowed
        "job_id": 0,
        "suggestion_id": 0,
        "user_id": 0,  # none exists: 404 for a lead
    }
    operations = {(method.upper(), path) for path, item in spec["paths"].items() for method in item}
    assert operations == set(MATRIX), "update MATRIX for new or removed endpoints"

    for (method, path), needed in sorted(MATRIX.items()):
        url = path.format(**ids)
        for role in (None, "annotator", "reviewer", "lead"):
            with service.client(role) as client:
                response = client.request(method, url, json={} if method != "GET" else None)
            if needed is None:
                assert response.status_code not in (401, 403), (method, path, role)
            elif role is None:
                assert response.status_code == 401, (method, path, role, response.text)
                assert response.json()["detail"].startswith("authentication required")
            elif RANK[role] < RANK[needed]:
                assert response.status_code == 403, (method, path, role, response.text)
                assert f"needs the {needed} role" in response.json()["detail"]
            else:
                assert response.status_code not in (401, 403), (method, path, role, response.text)
            if method == "POST" and path == "/api/auth/logout" and role is not None:
                service.tokens[role] = service.login(role, f"{role}-password").json()["token"]
