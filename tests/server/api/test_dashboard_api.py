"""The lead's dashboard over HTTP: the accounting of a scripted project (who did what, how
long, at which stage each video is) and work done outside the task queue, on SQLite and
PostgreSQL."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select

from server.db.models import Activity, TrackRevision, User, utcnow
from tests.live import LiveServer
from tests.server.api.calls import TRACK, add_user, call, claim, new_track, ok, settings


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
