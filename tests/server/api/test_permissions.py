"""The permission matrix: every endpoint in the OpenAPI document x every role + anonymous,
and project membership: a user who is not a member of the project (even an account with
the lead role) and a lead of another project who is only an annotator in this one.

A new endpoint must be added to ``MATRIX`` (the test fails otherwise), so none ships
without an explicit decision about who may call it. The roles of ``MATRIX`` are roles in
the project of the resource, except for the operations of ``NO_PROJECT``, whose role is the
account's own.
"""

from __future__ import annotations

import io
import pickle

import numpy as np

from server.db.models import Job, Suggestion
from tests.live import LiveServer
from tests.server.api.test_exports_api import wait_job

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
    ("DELETE", "/api/objects/{object_id}"): ANY,  # its author; a lead once a track is reviewed
    ("POST", "/api/objects/{object_id}/restore"): ANY,  # whoever deleted it, or a lead
    ("POST", "/api/videos/{video_id}/tracks"): ANY,
    ("GET", "/api/videos/{video_id}/tracks"): ANY,
    ("GET", "/api/tracks/{track_id}"): ANY,
    ("PUT", "/api/tracks/{track_id}"): ANY,
    ("DELETE", "/api/tracks/{track_id}"): ANY,  # its author while a draft, else a lead
    ("POST", "/api/tracks/{track_id}/restore"): ANY,  # whoever deleted it, or a lead
    ("GET", "/api/tracks/{track_id}/revisions"): ANY,
    ("GET", "/api/tracks/{track_id}/hints"): ANY,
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
    ("GET", "/api/suggestions/{suggestion_id}"): ANY,
    ("POST", "/api/suggestions/{suggestion_id}/accept"): ANY,
    ("GET", "/api/tracks/{track_id}/score"): ANY,
    ("POST", "/api/videos/{video_id}/double"): LEAD,
    ("DELETE", "/api/videos/{video_id}/double"): LEAD,
    ("GET", "/api/projects/{project_id}/agreement"): LEAD,
    ("GET", "/api/projects/{project_id}/members"): ANY,
    ("POST", "/api/projects/{project_id}/members"): LEAD,
    ("PATCH", "/api/projects/{project_id}/members/{user_id}"): LEAD,
    ("DELETE", "/api/projects/{project_id}/members/{user_id}"): LEAD,
}
NO_PROJECT = {
    ("GET", "/api/health"),
    ("POST", "/api/auth/login"),
    ("POST", "/api/auth/logout"),
    ("GET", "/api/me"),
    ("POST", "/api/users"),
    ("GET", "/api/users"),
    ("PATCH", "/api/users/{user_id}"),
    ("POST", "/api/projects"),
    ("GET", "/api/projects"),
    ("GET", "/api/tasks/next"),
}
RANK = {"annotator": 0, "reviewer": 1, "lead": 2}


def _resources(service: LiveServer, video: dict) -> dict[str, int]:
    """One of everything a path can name, in the service's project."""
    pid, vid = service.project_id, video["id"]
    with service.client("annotator") as client:
        track = client.post(
            f"/api/videos/{vid}/tracks",
            json={"keyframes": [{"t": 0, "x": 1, "y": 1, "kind": "ENTER"}]},
        ).json()
        obj = client.post(f"/api/videos/{vid}/objects", json={"label": "a"}).json()
        task = client.get("/api/tasks/next", params={"kind": "objects"}).json()
        client.post(f"/api/tasks/{task['id']}/release")
    with service.client("lead") as client:
        export = client.post(f"/api/projects/{pid}/exports", json={"format": "tapvid-davis"})
        record = {"video": np.zeros((2, 4, 4, 3), np.uint8), "points": np.zeros((0, 2, 2),
                  np.float32), "occluded": np.zeros((0, 2), bool)}  # fmt: skip
        upload = client.post(
            f"/api/projects/{pid}/imports",
            files={"file": ("d.pkl", io.BytesIO(pickle.dumps({"v": record})), "application/x")},
            data={"format": "tapvid-davis"},
        )
        assert export.status_code == 202 and upload.status_code == 202, upload.text
    wait_job(service, f"/api/exports/{export.json()['id']}")
    wait_job(service, f"/api/imports/{upload.json()['id']}")
    with service.db.write() as session:
        suggestion = Suggestion(
            video_id=vid, query={"t": 0, "x": 1.0, "y": 1.0}, points=[[1.0, 1.0]] * 20,
            occluded=[False] * 20, confidence=[1.0] * 20, model="test",
        )  # fmt: skip
        job = Job(kind="score", payload={"track_id": track["id"]}, status="done")
        session.add_all([suggestion, job])
        session.commit()
        suggestion_id, job_id = suggestion.id, job.id
    with service.client("lead") as client:  # a member for the member operations to act on
        extra = {"username": "extra", "password": "extra-password", "role": "annotator"}
        assert client.post("/api/users", json=extra).status_code == 201
        service.add_member(pid, "extra", "annotator")
        users = {u["username"]: u["id"] for u in client.get("/api/users").json()}
    return {
        "project_id": pid,
        "video_id": vid,
        "t": 0,
        "track_id": track["id"],
        "object_id": obj["id"],
        "export_id": export.json()["id"],
        "import_id": upload.json()["id"],
        "task_id": task["id"],
        "job_id": job_id,
        "suggestion_id": suggestion_id,
        "user_id": users["extra"],
    }


def _deletes_last(item: tuple[tuple[str, str], str | None]) -> tuple[bool, str, str]:
    (method, path), _ = item
    return method == "DELETE", path, method


def _call(service: LiveServer, role: str | None, method: str, url: str):  # noqa: ANN202
    with service.client(role) as client:
        return client.request(method, url, json={} if method != "GET" else None)


def test_every_endpoint_checks_authentication_and_role(service: LiveServer, video: dict) -> None:
    ids = _resources(service, video)
    with service.client("annotator") as client:
        spec = client.get("/openapi.json").json()
    operations = {(method.upper(), path) for path, item in spec["paths"].items() for method in item}
    assert operations == set(MATRIX), "update MATRIX for new or removed endpoints"

    for (method, path), needed in sorted(MATRIX.items(), key=_deletes_last):
        url = path.format(**ids)
        for role in (None, "annotator", "reviewer", "lead"):
            response = _call(service, role, method, url)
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


def test_membership_is_checked_for_every_project_operation(
    service: LiveServer, video: dict
) -> None:
    ids = _resources(service, video)
    with service.client("lead") as client:
        for name, role in (("outsider", "lead"), ("elsewhere", "lead")):
            created = client.post(
                "/api/users", json={"username": name, "password": f"{name}-password", "role": role}
            )
            assert created.status_code == 201, created.text
            service.tokens[name] = service.login(name, f"{name}-password").json()["token"]
    # "elsewhere" leads a project of their own and is only an annotator in this one.
    with service.client("elsewhere") as client:
        assert client.post("/api/projects", json={"name": "Theirs"}).status_code == 201
    service.add_member(service.project_id, "elsewhere", "annotator")

    for (method, path), needed in sorted(MATRIX.items()):
        if (method, path) in NO_PROJECT:
            continue
        url = path.format(**ids)
        response = _call(service, "outsider", method, url)
        assert response.status_code == 403, (method, path, response.text)
        assert "not a member of project" in response.json()["detail"], (method, path)
        if needed == LEAD:
            response = _call(service, "elsewhere", method, url)
            assert response.status_code == 403, (method, path, response.text)
            assert f"needs the lead role in project {service.project_id}" in response.json()[
                "detail"
            ], (method, path)  # fmt: skip
    # What belongs to no project is the account's: the outsider sees none of this project.
    with service.client("outsider") as client:
        assert client.get("/api/projects").json() == []
        assert client.get("/api/tasks/next", params={"kind": "objects"}).status_code == 204
