"""The three-stage workflow over HTTP (issue 6): queues, leases, rounds, the review rule,
concurrent claims and accounting, on SQLite and PostgreSQL."""

from __future__ import annotations

import threading
from datetime import datetime, timedelta
from typing import Any

import httpx
from sqlalchemy import select, update

from server.db.models import Activity, Task, TrackRevision, User, utcnow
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


def _retime(
    service: LiveServer, actions: list[tuple[str, str, int]], edits: list[tuple[str, int]]
) -> None:
    """Set the time of every activity row and track revision (in id order) to the script's
    ``start + seconds``, checking that each row is the action the script expects."""
    start = utcnow() - timedelta(days=1)
    with service.db.write() as session:
        names = {u.id: u.username for u in session.scalars(select(User))}
        rows = list(session.scalars(select(Activity).order_by(Activity.id)))
        assert [(names[r.user_id], r.action) for r in rows] == [(u, a) for u, a, _ in actions]
        for row, (_, _, seconds) in zip(rows, actions, strict=True):
            row.at = start + timedelta(seconds=seconds)
        revisions = list(session.scalars(select(TrackRevision).order_by(TrackRevision.id)))
        assert [names[r.author_id] for r in revisions] == [u for u, _ in edits]
        for revision, (_, seconds) in zip(revisions, edits, strict=True):
            revision.created_at = start + timedelta(seconds=seconds)
        session.commit()


def test_accounting_equals_what_the_script_implies(service: LiveServer, video: dict) -> None:
    settings(service, points_per_object=1, box_interval=30, idle_seconds=120)
    add_user(service, "alice", "annotator")
    add_user(service, "bob")
    add_user(service, "carol")
    vid = video["id"]
    objects = claim(service, "alice", "objects")
    ok(call(service, "alice", "POST", f"/api/tasks/{objects['id']}/heartbeat"))
    obj = ok(
        call(
            service,
            "alice",
            "POST",
            f"/api/videos/{vid}/objects",
            json={"label": "ball", "boxes": {"0": [1, 1, 9, 9], "19": [2, 2, 9, 9]}},
        ),
        201,
    )
    ok(call(service, "alice", "POST", f"/api/tasks/{objects['id']}/complete"))
    points = claim(service, "alice", "points")
    two_segments = [
        {"t": 0, "x": 5.0, "y": 5.0, "kind": "ENTER"},
        {"t": 5, "x": 9.0, "y": 5.0, "kind": "EXIT"},
        {"t": 10, "x": 9.0, "y": 9.0, "kind": "ENTER"},
    ]
    track = new_track(service, "alice", vid, object_id=obj["id"], keyframes=two_segments)
    ok(call(service, "alice", "POST", f"/api/tasks/{points['id']}/heartbeat"))
    final = [*two_segments, {"t": 15, "x": 12.0, "y": 9.0, "kind": "MOVE"}]
    ok(
        call(
            service,
            "alice",
            "PUT",
            f"/api/tracks/{track['id']}",
            json={"base_revision": 1, "keyframes": final},
        )
    )
    ok(call(service, "alice", "POST", f"/api/tasks/{points['id']}/complete"))
    first_review = claim(service, "bob", "review")
    ok(call(service, "bob", "POST", f"/api/tasks/{first_review['id']}/heartbeat"))
    corrected = [*final[:3], {**final[3], "x": 13.0}]
    ok(
        call(
            service,
            "bob",
            "POST",
            f"/api/tracks/{track['id']}/review",
            json={"verdict": "correct", "base_revision": 2, "keyframes": corrected},
        )
    )
    second_review = claim(service, "carol", "review")
    ok(
        call(
            service,
            "carol",
            "POST",
            f"/api/tracks/{track['id']}/review",
            json={"verdict": "agree", "base_revision": 3},
        )
    )

    _retime(
        service,
        [
            ("alice", "claim", 0),
            ("alice", "heartbeat", 60),
            ("alice", "complete", 100),
            ("alice", "claim", 1000),  # 900 s idle: not counted
            ("alice", "heartbeat", 1090),
            ("alice", "submit", 1200),
            ("alice", "complete", 1210),
            ("bob", "claim", 2000),
            ("bob", "heartbeat", 2100),
            ("bob", "review", 2110),
            ("carol", "claim", 3000),
            ("carol", "review", 3500),  # idle: nothing
        ],
        [("alice", 1030), ("alice", 1150), ("bob", 2110)],
    )
    board = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/dashboard"))
    ids = {u["username"]: u["id"] for u in ok(call(service, "lead", "GET", "/api/users"))}
    time = {(r["username"], r["task_id"], r["stage"]): r["active_seconds"] for r in board["time"]}
    assert time == {
        ("alice", objects["id"], "objects"): 100,  # 60 + 40
        ("alice", points["id"], "points"): 210,  # 30 + 60 + 60 + 50 + 10 (edits included)
        ("bob", first_review["id"], "review"): 110,  # 100 + 10 + the correction at once
    }
    assert second_review["id"] not in {r["task_id"] for r in board["time"]}
    users = {u["username"]: u for u in board["users"]}
    assert users["alice"]["by_stage"] == {"objects": 100, "points": 210, "review": 0}
    assert users["bob"]["active_seconds"] == 110 and ids["bob"] == users["bob"]["user_id"]
    work = ("tasks_done", "tracks_created", "revisions_saved", "reviews")
    assert {n: tuple(users[n][k] for k in work) for n in ("alice", "bob", "carol")} == {
        "alice": (2, 1, 2, 0),  # objects and points; the track; its two saves
        "bob": (0, 0, 1, 1),  # the correction
        "carol": (0, 0, 0, 1),  # listed although her time was all idle
    }
    [row] = board["videos"]
    # annotators: the authors of stored work, alice (annotated) and bob (corrected); carol only
    # agreed, which stores no annotation
    assert row["active_seconds"] == 420 and row["annotators"] == 2
    assert (row["segments"], row["clicks_per_segment"], row["frames_per_segment"]) == (2, 2, 8)
    assert row["rounds_per_track"] == 2
    totals = board["totals"]
    assert (totals["clicks"], totals["annotators_per_video"], totals["active_seconds"]) == (
        4,
        2,
        420,
    )
    csv = call(
        service,
        "lead",
        "GET",
        f"/api/projects/{service.project_id}/dashboard.csv",
        params={"table": "time"},
    )
    assert csv.text.splitlines()[0] == "user_id,username,task_id,video_id,stage,active_seconds"
    assert f"{ids['alice']},alice,{points['id']},{vid},points,210.0" in csv.text.splitlines()
    people = call(
        service,
        "lead",
        "GET",
        f"/api/projects/{service.project_id}/dashboard.csv",
        params={"table": "users"},
    ).text.splitlines()
    assert people[0] == (
        "user_id,username,active_seconds,objects_seconds,points_seconds,review_seconds,"
        "double_seconds,tasks_done,tracks_created,revisions_saved,reviews"
    )
    assert f"{ids['alice']},alice,310.0,100.0,210.0,0.0,0.0,2,1,2,0" in people
    assert f"{ids['carol']},carol,0.0,0.0,0.0,0.0,0.0,0,0,0,1" in people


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


def test_the_dashboard_counts_work_done_outside_the_task_queue(
    service: LiveServer, video: dict
) -> None:
    """Tracks saved, submitted and agreed without ever taking a task: the video is not
    stuck at "objects", and its annotators are the people who stored annotations."""
    vid = video["id"]
    track = new_track(service, "annotator", vid, keyframes=TRACK)
    ok(call(service, "annotator", "POST", f"/api/tracks/{track['id']}/submit"))
    review = claim(service, "reviewer", "review")
    verdict = {"verdict": "agree", "base_revision": track["revision"]}
    ok(call(service, "reviewer", "POST", f"/api/tracks/{track['id']}/review", json=verdict))
    assert review["kind"] == "review"
    board = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/dashboard"))
    [row] = [v for v in board["videos"] if v["video_id"] == vid]
    assert row["tracks"]["accepted"] == 1 and row["stage"] != "objects", row
    assert row["annotators"] == 1, row  # the reviewer agreed: no annotation of theirs stored
