"""Leads change users over HTTP: role, deactivation (their sessions end, their tasks go back
to the queue), a new password, the last active lead kept, and the errors of bad requests;
and the same from the command line (``tapvid-annotator user set``)."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from sqlalchemy import select, update

from server.cli.main import main
from server.config import Settings
from server.db.models import User
from tests.live import LiveServer


def user_id(service: LiveServer, name: str) -> int:
    with service.client("lead") as client:
        return next(u["id"] for u in client.get("/api/users").json() if u["username"] == name)


def patch(service: LiveServer, name: str, **body: Any) -> Any:
    with service.client("lead") as client:
        return client.patch(f"/api/users/{user_id(service, name)}", json=body)


def test_a_deactivated_user_is_signed_out_and_their_tasks_are_freed(
    service: LiveServer, video: dict
) -> None:
    with service.client("annotator") as client:
        task = client.get("/api/tasks/next?kind=objects").json()
        assert task["state"] == "claimed" and task["assignee"] == "annotator"

    response = patch(service, "annotator", active=False)
    assert response.status_code == 200, response.text
    assert response.json() == {
        "id": user_id(service, "annotator"),
        "username": "annotator",
        "role": "annotator",
        "active": False,
    }
    with service.client("annotator") as client:
        assert client.get("/api/me").status_code == 401
    assert service.login("annotator", "annotator-password").status_code == 401
    with service.client("lead") as client:
        freed = client.get(f"/api/tasks/{task['id']}").json()
    assert (freed["state"], freed["assignee"]) == ("open", None)

    assert patch(service, "annotator", active=True).json()["active"] is True
    assert service.login("annotator", "annotator-password").status_code == 200


def test_a_new_password_ends_the_old_sessions(service: LiveServer) -> None:
    assert patch(service, "reviewer", password="a-new-long-password").status_code == 200
    with service.client("reviewer") as client:
        assert client.get("/api/me").status_code == 401
    assert service.login("reviewer", "reviewer-password").status_code == 401
    assert service.login("reviewer", "a-new-long-password").status_code == 200


def test_a_role_change_in_the_project_takes_back_the_reviews_it_no_longer_allows(
    service: LiveServer, video: dict
) -> None:
    """Reviews are a project's: a new role in the project (not the account's) decides."""
    keyframes = [
        {"t": 0, "x": 5, "y": 5, "kind": "ENTER"},
        {"t": 9, "x": 9, "y": 9, "kind": "EXIT"},
    ]
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes})
        assert client.post(f"/api/tracks/{track.json()['id']}/submit").status_code == 200
    with service.client("reviewer") as client:
        review = client.get("/api/tasks/next?kind=review").json()
    assert review["kind"] == "review" and review["assignee"] == "reviewer"

    with service.client("lead") as client:
        users = {u["username"]: u["id"] for u in client.get("/api/users").json()}
        member = f"/api/projects/{service.project_id}/members/{users['reviewer']}"
        assert client.patch(member, json={"role": "annotator"}).json()["role"] == "annotator"
    with service.client("reviewer") as client:  # still signed in, with the new role
        project = client.get(f"/api/projects/{service.project_id}").json()
        assert project["role"] == "annotator"
        assert client.get("/api/tasks/next?kind=review").status_code == 403
    with service.client("lead") as client:
        assert client.get(f"/api/tasks/{review['id']}").json()["state"] == "open"


def test_the_last_active_lead_stays_and_bad_requests_change_nothing(
    service: LiveServer,
) -> None:
    for body in ({"role": "reviewer"}, {"active": False}):
        response = patch(service, "lead", **body)
        assert response.status_code == 409, response.text
        assert "only active lead" in response.json()["detail"]
    with service.client("lead") as client:
        for body, message in (
            ({"role": "boss"}, "role"),
            ({"password": "short"}, "password"),
            ({"name": "x"}, "name"),
        ):
            response = client.patch(f"/api/users/{user_id(service, 'annotator')}", json=body)
            assert response.status_code == 422 and message in response.json()["detail"]
        assert client.patch("/api/users/999", json={"active": False}).status_code == 404
        users = {u["username"]: (u["role"], u["active"]) for u in client.get("/api/users").json()}
    assert users == {
        "annotator": ("annotator", True),
        "reviewer": ("reviewer", True),
        "lead": ("lead", True),
    }
    assert patch(service, "reviewer", role="lead").status_code == 200
    assert patch(service, "lead", role="reviewer").status_code == 200  # another lead remains


def test_user_set_on_the_command_line(
    service: LiveServer,
    settings: Settings,
    monkeypatch,
    capsys,  # noqa: ANN001
) -> None:
    monkeypatch.setenv("TAPVID_DATABASE_URL", settings.sqlalchemy_url)
    data = ["--data-dir", str(settings.data_dir)]
    assert main(["user", "set", "annotator", "--inactive", *data]) == 0
    assert "annotator: annotator, inactive" in capsys.readouterr().out
    assert service.login("annotator", "annotator-password").status_code == 401
    assert main(["user", "set", "annotator", "--active", "--role", "reviewer", *data]) == 0
    assert "annotator: reviewer, active" in capsys.readouterr().out
    assert service.login("annotator", "annotator-password").status_code == 200
    for argv, message in (
        (["nobody", "--inactive"], "no user 'nobody'"),
        (["lead", "--inactive"], "only active lead"),
        (["lead"], "nothing to change"),
    ):
        assert main(["user", "set", *argv, *data]) == 2
        assert message in capsys.readouterr().err


def test_two_leads_demoting_each_other_at_once_leave_one_lead(service: LiveServer) -> None:
    with service.client("lead") as client:
        body = {"username": "lead2", "password": "lead2-password", "role": "lead"}
        assert client.post("/api/users", json=body).status_code == 201
    ids = {"lead": user_id(service, "lead"), "lead2": user_id(service, "lead2")}
    for _ in range(5):
        for name in ids:  # fresh sessions: a demoted lead's token keeps working
            service.tokens[name] = service.login(name, f"{name}-password").json()["token"]
        barrier = threading.Barrier(2)

        def demote(actor: str, target: str, barrier: threading.Barrier = barrier) -> int:
            with service.client(actor) as client:
                barrier.wait()
                url = f"/api/users/{ids[target]}"
                return client.patch(url, json={"role": "reviewer"}).status_code

        with ThreadPoolExecutor(2) as pool:
            statuses = sorted(pool.map(demote, ["lead", "lead2"], ["lead2", "lead"]))
        with service.db.read() as session:
            leads = session.scalars(select(User.id).where(User.role == "lead", User.active)).all()
        # Either both passed the role check and the second met the lock (409), or one ran
        # first and the other was no lead any more (403).
        assert statuses in ([200, 409], [200, 403]) and len(leads) == 1, (statuses, leads)
        with service.db.write() as session:  # both leads again for the next round
            session.execute(update(User).where(User.id.in_(ids.values())).values(role="lead"))
            session.commit()
