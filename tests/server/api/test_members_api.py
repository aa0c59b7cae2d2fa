"""Project members over HTTP: a lead adds, changes and removes them; a project keeps a lead;
someone taken out gives back what they hold there; bad requests change nothing."""

from __future__ import annotations

from tests.live import LiveServer


def _ids(service: LiveServer) -> dict[str, int]:
    with service.client("lead") as client:
        return {u["username"]: u["id"] for u in client.get("/api/users").json()}


def test_a_lead_manages_the_members_of_a_project(service: LiveServer) -> None:
    pid, ids = service.project_id, _ids(service)
    members = f"/api/projects/{pid}/members"
    with service.client("lead") as client:
        listed = client.get(members).json()
        assert sorted((m["username"], m["role"], m["active"]) for m in listed) == [
            ("annotator", "annotator", True),
            ("lead", "lead", True),
            ("reviewer", "reviewer", True),
        ]
        again = client.post(members, json={"username": "annotator", "role": "lead"})
        assert again.status_code == 409 and "already a member" in again.json()["detail"]
        unknown = client.post(members, json={"username": "nobody", "role": "annotator"})
        assert unknown.status_code == 422 and "no user named 'nobody'" in unknown.json()["detail"]
        bad = client.post(members, json={"username": "annotator", "role": "boss"})
        assert bad.status_code == 422

        second = client.post("/api/projects", json={"name": "Second"}).json()
        assert second["role"] == "lead"
    with service.client("annotator") as client:  # not a member of the second project yet
        assert [p["name"] for p in client.get("/api/projects").json()] == ["Test project"]
        assert client.get(f"/api/projects/{second['id']}").status_code == 403
    service.add_member(second["id"], "annotator", "lead")
    with service.client("annotator") as client:  # lead there, annotator here
        roles = {p["name"]: p["role"] for p in client.get("/api/projects").json()}
        assert roles == {"Test project": "annotator", "Second": "lead"}
        assert client.get(f"/api/projects/{second['id']}/dashboard").status_code == 200
        assert client.get(f"/api/projects/{pid}/dashboard").status_code == 403

    with service.client("lead") as client:
        changed = client.patch(f"{members}/{ids['annotator']}", json={"role": "reviewer"})
        assert changed.status_code == 200 and changed.json()["role"] == "reviewer"
        assert client.delete(f"{members}/{ids['annotator']}").status_code == 204
        assert client.delete(f"{members}/{ids['annotator']}").status_code == 404
    with service.client("annotator") as client:
        assert [p["name"] for p in client.get("/api/projects").json()] == ["Second"]


def test_a_project_keeps_a_lead(service: LiveServer) -> None:
    pid, ids = service.project_id, _ids(service)
    lead = f"/api/projects/{pid}/members/{ids['lead']}"
    with service.client("lead") as client:
        for response in (client.delete(lead), client.patch(lead, json={"role": "reviewer"})):
            assert response.status_code == 409 and "last lead" in response.json()["detail"]
    with service.client("lead") as client:
        members = f"/api/projects/{pid}/members/{ids['reviewer']}"
        assert client.patch(members, json={"role": "lead"}).status_code == 200
        assert client.patch(lead, json={"role": "reviewer"}).status_code == 200  # one remains
    with service.client("reviewer") as client:
        assert client.get(f"/api/projects/{pid}/dashboard").status_code == 200


def test_someone_taken_out_gives_back_the_tasks_they_hold(service: LiveServer, video: dict) -> None:
    ids = _ids(service)
    with service.client("annotator") as client:
        task = client.get("/api/tasks/next", params={"kind": "objects"}).json()
        assert task["assignee"] == "annotator"
        obj = client.post(f"/api/videos/{video['id']}/objects", json={"label": "kept"})
        assert obj.status_code == 201
    with service.client("lead") as client:
        members = f"/api/projects/{service.project_id}/members/{ids['annotator']}"
        assert client.delete(members).status_code == 204
        assert client.get(f"/api/tasks/{task['id']}").json()["state"] == "open"
        labels = [o["label"] for o in client.get(f"/api/videos/{video['id']}/objects").json()]
        assert labels == ["kept"]  # their work stays
    with service.client("annotator") as client:
        assert client.get(f"/api/videos/{video['id']}").status_code == 403
        assert client.get("/api/tasks/next", params={"kind": "objects"}).status_code == 204
