"""The three-stage workflow over HTTP (issue 6): queues, leases, rounds, the review rule and
concurrent claims, on SQLite and PostgreSQL (the accounting it feeds: test_dashboard_api.py)."""

from __future__ import annotations

import threading
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import update

from server.db.models import Task, User, utcnow
from tests.live import LiveServer
from tests.server.api.calls import TRACK, add_user, call, claim, new_track, ok, settings


def lead_tasks(service: LiveServer) -> list[dict[str, Any]]:
    return ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/tasks"))


def deactivate(service: LiveServer, *names: str) -> None:
    with service.db.write() as session:
        session.execute(update(User).where(User.username.in_(names)).values(active=False))
        session.commit()


def test_a_project_played_through_objects_points_review_correct_agree(
    service: LiveServer, video: dict
) -> None:
    settings(service, points_per_object=1, box_interval=10)
    add_user(service, "alice")
    add_user(service, "bob")
    vid = video["id"]

    # Stage 1: alice claims the video's objects task; boxes are due on 0, 10 and 19.
    task = claim(service, "alice", "objects")
    assert task is not None and (task["kind"], task["video_id"]) == ("objects", vid)
    assert task["state"] == "claimed" and task["assignee"] == "alice"
    assert claim(service, "bob", "objects") is None
    assert claim(service, "alice", "objects")["id"] == task["id"]  # the held task again
    obj = ok(
        call(
            service,
            "alice",
            "POST",
            f"/api/videos/{vid}/objects",
            json={"label": "cup", "boxes": {"0": [1, 1, 20, 20]}},
        ),
        201,
    )
    refused = call(service, "alice", "POST", f"/api/tasks/{task['id']}/complete")
    assert refused.status_code == 409 and "frames 10, 19" in refused.json()["detail"]
    assert call(service, "bob", "POST", f"/api/tasks/{task['id']}/complete").status_code == 409
    boxes = {str(t): [1, 1, 20, 20] for t in (0, 10, 19)}
    ok(
        call(
            service,
            "alice",
            "PUT",
            f"/api/objects/{obj['id']}",
            json={"base_revision": 1, "boxes": boxes},
        )
    )
    assert (
        ok(call(service, "alice", "POST", f"/api/tasks/{task['id']}/complete"))["state"] == "done"
    )

    # Stage 2: one points task per object; completing it submits the object's tracks.
    points = claim(service, "alice", "points")
    assert points is not None and points["object_id"] == obj["id"]
    refused = call(service, "alice", "POST", f"/api/tasks/{points['id']}/complete")
    assert refused.status_code == 409 and "0 of its 1 point tracks" in refused.json()["detail"]
    track = new_track(service, "alice", vid, object_id=obj["id"])
    ok(call(service, "alice", "POST", f"/api/tasks/{points['id']}/complete"))
    tid = track["id"]
    assert ok(call(service, "alice", "GET", f"/api/tracks/{tid}"))["state"] == "in_review"
    again = call(service, "alice", "POST", f"/api/tracks/{tid}/submit")
    assert again.status_code == 409 and "only a draft" in again.json()["detail"]
    frozen = call(
        service,
        "alice",
        "PUT",
        f"/api/tracks/{tid}",
        json={"base_revision": 1, "keyframes": TRACK[:1]},
    )
    assert frozen.status_code == 409 and "in review" in frozen.json()["detail"]

    # Round 1: never alice's own review; bob corrects frame 10.
    assert (
        call(service, "annotator", "GET", "/api/tasks/next", params={"kind": "review"}).status_code
        == 403
    )
    assert claim(service, "alice", "review") is None
    review = claim(service, "bob", "review")
    assert review is not None and (review["track_id"], review["round"]) == (tid, 1)
    url = f"/api/tracks/{tid}/review"
    corrected = [TRACK[0], {**TRACK[1], "x": 23.0, "y": 24.0}, TRACK[2]]
    not_holder = call(
        service, "reviewer", "POST", url, json={"verdict": "agree", "base_revision": 1}
    )
    assert not_holder.status_code == 409 and "do not hold" in not_holder.json()["detail"]
    no_keys = call(service, "bob", "POST", url, json={"verdict": "correct", "base_revision": 1})
    assert no_keys.status_code == 422
    stale = call(
        service,
        "bob",
        "POST",
        url,
        json={"verdict": "correct", "base_revision": 0, "keyframes": corrected},
    )
    assert stale.status_code == 409
    out = ok(
        call(
            service,
            "bob",
            "POST",
            url,
            json={
                "verdict": "correct",
                "base_revision": 1,
                "keyframes": corrected,
                "comment": "drifted",
            },
        )
    )
    assert (out["track"]["state"], out["track"]["revision"], out["next_round"]) == (
        "in_review",
        2,
        2,
    )

    # Round 2: bob edited it, so alice (or the seeded reviewer) reviews; alice agrees.
    assert claim(service, "bob", "review") is None
    second = claim(service, "alice", "review")
    assert second is not None and second["round"] == 2
    out = ok(call(service, "alice", "POST", url, json={"verdict": "agree", "base_revision": 2}))
    assert (out["track"]["state"], out["next_round"]) == ("accepted", None)

    rounds = ok(call(service, "annotator", "GET", f"/api/tracks/{tid}/rounds"))
    ids = {u["username"]: u["id"] for u in ok(call(service, "lead", "GET", "/api/users"))}
    assert [(r["number"], r["editors"], r["reviewer_id"], r["verdict"]) for r in rounds] == [
        (1, [ids["alice"]], ids["bob"], "correct"),
        (2, [ids["bob"]], ids["alice"], "agree"),
    ]
    assert rounds[0]["comment"] == "drifted"
    assert [kf["t"] for kf in rounds[0]["diff"]["added"]] == [0, 10, 19]
    assert rounds[0]["diff"]["displacement"] is None
    diff = rounds[1]["diff"]
    assert (diff["added"], diff["deleted"]) == ([], [])
    [moved] = diff["moved"]
    assert moved["t"] == 10 and abs(moved["distance"] - 5.0) < 1e-9
    assert diff["displacement"][0] == 0 and abs(diff["displacement"][10] - 5.0) < 1e-6
    assert abs(diff["max_displacement"] - 5.0) < 1e-6

    board = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/dashboard"))
    [row] = board["videos"]
    assert row["stage"] == "done" and row["tracks"]["accepted"] == 1
    assert {k: row["tasks"][k]["done"] for k in ("objects", "points", "review")} == {
        "objects": 1,
        "points": 1,
        "review": 2,
    }
    assert (row["rounds_per_track"], row["segments"], row["clicks_per_segment"]) == (2, 1, 3)
    assert row["frames_per_segment"] == 20 and row["annotators"] == 2
    csv = call(service, "lead", "GET", f"/api/projects/{service.project_id}/dashboard.csv")
    assert csv.headers["content-type"].startswith("text/csv")
    header, line = csv.text.splitlines()
    assert header.startswith("video_id,name,stage") and line.startswith(f"{vid},")
    assert ",done," in line


def test_leases_expire_and_the_task_returns_to_the_queue(service: LiveServer, video: dict) -> None:
    add_user(service, "alice", "annotator")
    add_user(service, "bob", "annotator")
    task = claim(service, "alice", "objects")
    assert task is not None and claim(service, "bob", "objects") is None
    beat = ok(call(service, "alice", "POST", f"/api/tasks/{task['id']}/heartbeat"))
    lease = datetime.fromisoformat
    assert lease(beat["lease_expires_at"]) >= lease(task["lease_expires_at"])
    with service.db.write() as session:
        session.execute(
            update(Task)
            .where(Task.id == task["id"])
            .values(lease_expires_at=utcnow() - timedelta(minutes=1))
        )
        session.commit()
    [listed] = [t for t in lead_tasks(service) if t["id"] == task["id"]]
    assert listed["state"] == "open" and "lease of alice expired" in listed["reason"]
    taken = claim(service, "bob", "objects")
    assert taken is not None and taken["id"] == task["id"] and taken["assignee"] == "bob"
    for action in ("heartbeat", "complete", "release"):
        late = call(service, "alice", "POST", f"/api/tasks/{task['id']}/{action}")
        assert late.status_code == 409 and "do not hold" in late.json()["detail"], action
    released = ok(call(service, "bob", "POST", f"/api/tasks/{task['id']}/release"))
    assert (released["state"], released["assignee"]) == ("open", None)
    assert claim(service, "alice", "objects")["id"] == task["id"]
    ids = {u["username"]: u["id"] for u in ok(call(service, "lead", "GET", "/api/users"))}
    moved = ok(
        call(
            service, "lead", "POST", f"/api/tasks/{task['id']}/assign", json={"user_id": ids["bob"]}
        )
    )
    assert moved["assignee"] == "bob"
    back = ok(
        call(service, "lead", "POST", f"/api/tasks/{task['id']}/assign", json={"user_id": None})
    )
    assert back["state"] == "open"
    assert call(service, "lead", "POST", "/api/tasks/999/release").status_code == 404
    assert (
        call(service, "alice", "GET", "/api/tasks/next", params={"kind": "boxes"}).status_code
        == 422
    )


def _holder_sequence(service: LiveServer, team: list[str], tid: int, rounds: int) -> None:
    """Run ``rounds`` review rounds of track ``tid``, each corrected by its reviewer but the
    last, who agrees; every member asks in a rotating order, and the first member who did not
    edit the round and is not its last editor gets the task."""
    ids = {u["username"]: u["id"] for u in ok(call(service, "lead", "GET", "/api/users"))}
    for n in range(rounds):
        current = ok(call(service, "lead", "GET", f"/api/tracks/{tid}/rounds"))[-1]
        revisions = ok(call(service, "lead", "GET", f"/api/tracks/{tid}/revisions"))
        forbidden = {*current["editors"], revisions[-1]["author_id"]}
        order = team[n % len(team) :] + team[: n % len(team)]
        holder = None
        for member in order:
            task = claim(service, member, "review")
            if task is None:
                assert ids[member] in forbidden, (member, current)
                continue
            assert ids[member] not in forbidden and task["round"] == current["number"]
            holder = member
            break
        assert holder is not None, f"nobody took round {current['number']}"
        track = ok(call(service, holder, "GET", f"/api/tracks/{tid}"))
        body: dict[str, Any] = {"verdict": "agree", "base_revision": track["revision"]}
        if n < rounds - 1:
            moved = [{**kf, "x": kf["x"] + 1} for kf in track["keyframes"]]
            body.update(verdict="correct", keyframes=moved)
        ok(call(service, holder, "POST", f"/api/tracks/{tid}/review", json=body))
    assert ok(call(service, "lead", "GET", f"/api/tracks/{tid}"))["state"] == "accepted"


def test_never_your_own_review_with_two_three_and_five_users(
    service: LiveServer, video: dict
) -> None:
    deactivate(service, "reviewer", "annotator")
    settings(service, min_review_rounds=2)
    add_user(service, "u1")
    vid = video["id"]

    # Two users (lead, u1): u1's track goes to the lead, then back to u1, and so on.
    first = new_track(service, "u1", vid)
    ok(call(service, "u1", "POST", f"/api/tracks/{first['id']}/submit"))
    _holder_sequence(service, ["u1", "lead"], first["id"], 3)
    # An agreement leaves the same revision for another reviewer: with two there is none.
    second = new_track(service, "u1", vid)
    ok(call(service, "u1", "POST", f"/api/tracks/{second['id']}/submit"))
    assert claim(service, "u1", "review") is None
    assert claim(service, "lead", "review")["track_id"] == second["id"]
    ok(
        call(
            service,
            "lead",
            "POST",
            f"/api/tracks/{second['id']}/review",
            json={"verdict": "agree", "base_revision": 1},
        )
    )
    assert claim(service, "lead", "review") is None
    [waiting] = [
        t for t in lead_tasks(service) if t["track_id"] == second["id"] and t["state"] != "done"
    ]
    assert waiting["state"] == "waiting"
    assert waiting["reason"] == "needs a reviewer other than u1 and lead"
    u1 = ok(call(service, "u1", "GET", "/api/me"))["id"]
    refused = call(
        service, "lead", "POST", f"/api/tasks/{waiting['id']}/assign", json={"user_id": u1}
    )
    assert refused.status_code == 409 and "may not review" in refused.json()["detail"]

    # Three users: u2 may take it, and agreeing makes two reviewed rounds: accepted.
    add_user(service, "u2")
    task = claim(service, "u2", "review")
    assert task is not None and task["id"] == waiting["id"]
    out = ok(
        call(
            service,
            "u2",
            "POST",
            f"/api/tracks/{second['id']}/review",
            json={"verdict": "agree", "base_revision": 1},
        )
    )
    assert out["track"]["state"] == "accepted"
    third = new_track(service, "u2", vid)
    ok(call(service, "u2", "POST", f"/api/tracks/{third['id']}/submit"))
    _holder_sequence(service, ["u2", "u1", "lead"], third["id"], 4)

    # Five users.
    add_user(service, "u3")
    add_user(service, "u4")
    fourth = new_track(service, "u3", vid)
    ok(call(service, "u3", "POST", f"/api/tracks/{fourth['id']}/submit"))
    _holder_sequence(service, ["u3", "u4", "u1", "u2", "lead"], fourth["id"], 6)


def test_concurrent_claims_never_hand_one_task_to_two_people(
    service: LiveServer, video: dict
) -> None:
    names = [f"r{i}" for i in range(8)]
    for name in names:
        add_user(service, name)
    for _ in range(5):
        track = new_track(service, "annotator", video["id"])
        ok(call(service, "annotator", "POST", f"/api/tracks/{track['id']}/submit"))
    barrier = threading.Barrier(len(names))
    got: dict[str, int | None] = {}

    def take(name: str) -> None:
        with service.client(name) as client:
            barrier.wait()
            response = client.get("/api/tasks/next", params={"kind": "review"})
        assert response.status_code in (200, 204), response.text
        got[name] = response.json()["id"] if response.status_code == 200 else None

    threads = [threading.Thread(target=take, args=(name,)) for name in names]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    claimed = [task_id for task_id in got.values() if task_id is not None]
    assert len(got) == len(names) and len(claimed) == 5 and len(set(claimed)) == 5
    holders = {t["id"]: t["assignee"] for t in lead_tasks(service) if t["kind"] == "review"}
    assert {holders[task_id] for task_id in claimed} == {n for n, i in got.items() if i}


def test_comments_are_pinned_to_frames_and_bad_requests_change_nothing(
    service: LiveServer, video: dict
) -> None:
    track = new_track(service, "annotator", video["id"])
    url = f"/api/tracks/{track['id']}/comments"
    text = "<b>drifts</b> here"
    made = ok(call(service, "reviewer", "POST", url, json={"t": 12, "text": text}), 201)
    assert (made["t"], made["text"]) == (12, text)
    outside = call(service, "reviewer", "POST", url, json={"t": 20, "text": "x"})
    assert outside.status_code == 422 and "outside the video" in outside.json()["detail"]
    assert call(service, "reviewer", "POST", url, json={"t": 1, "text": ""}).status_code == 422
    assert [c["text"] for c in ok(call(service, "annotator", "GET", url))] == [text]
    not_in_review = call(
        service,
        "reviewer",
        "POST",
        f"/api/tracks/{track['id']}/review",
        json={"verdict": "agree", "base_revision": 1},
    )
    assert not_in_review.status_code == 409 and "not in review" in not_in_review.json()["detail"]
    add_user(service, "mallory", "annotator")
    foreign = call(service, "mallory", "POST", f"/api/tracks/{track['id']}/submit")
    assert foreign.status_code == 403
    assert ok(call(service, "annotator", "GET", f"/api/tracks/{track['id']}"))["state"] == "draft"
    assert ok(call(service, "annotator", "GET", f"/api/tracks/{track['id']}/rounds")) == []
    bad = call(
        service, "lead", "PATCH", f"/api/projects/{service.project_id}", json={"lease_minutes": 0}
    )
    assert bad.status_code == 422
    url = f"/api/projects/{service.project_id}"
    assert call(service, "lead", "PATCH", url, json={"name": ""}).status_code == 422
    project = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}"))
    assert (project["lease_minutes"], project["min_review_rounds"]) == (30, 1)
    assert project["name"] == "Test project"
    assert ok(call(service, "lead", "PATCH", url, json={"name": "Renamed"}))["name"] == "Renamed"
