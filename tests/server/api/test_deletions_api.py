"""Deleting tracks and objects over HTTP: who may, that the deleted are left out of lists,
tasks, figures and exports and can be restored as they were; and that a track visible on no
frame can be neither submitted nor agreed with."""

from __future__ import annotations

from pathlib import Path

from model.tapvid import read_dataset
from tests.live import LiveServer
from tests.server.api.calls import TRACK, add_user, call, claim, new_track, ok, settings
from tests.server.api.test_exports_api import export


def _ids(service: LiveServer, who: str, url: str, **params: object) -> list[int]:
    return [t["id"] for t in ok(call(service, who, "GET", url, params=params))]


def test_an_author_deletes_a_draft_and_restores_it_as_it_was(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    keep = new_track(service, "annotator", vid)
    gone = new_track(service, "annotator", vid, tag="wrong point")
    edited = ok(
        call(
            service,
            "annotator",
            "PUT",
            f"/api/tracks/{gone['id']}",
            json={"base_revision": 1, "keyframes": TRACK[:2]},
        )
    )
    tracks_url = f"/api/videos/{vid}/tracks"

    assert call(service, "annotator", "DELETE", f"/api/tracks/{gone['id']}").status_code == 204
    assert _ids(service, "annotator", tracks_url) == [keep["id"]]
    missing = call(service, "annotator", "GET", f"/api/tracks/{gone['id']}")
    assert missing.status_code == 404 and "restore" in missing.json()["detail"]
    stale = call(
        service,
        "annotator",
        "PUT",
        f"/api/tracks/{gone['id']}",
        json={"base_revision": 2, "keyframes": TRACK},
    )
    assert stale.status_code == 404
    again = call(service, "annotator", "DELETE", f"/api/tracks/{gone['id']}")
    assert again.status_code == 404
    assert (
        call(service, "annotator", "GET", tracks_url, params={"deleted": True}).status_code == 403
    )
    [listed] = ok(call(service, "lead", "GET", tracks_url, params={"deleted": True}))
    assert listed["id"] == gone["id"] and listed["deleted_at"] is not None
    history = ok(call(service, "annotator", "GET", f"/api/tracks/{gone['id']}/revisions"))
    assert [r["revision"] for r in history] == [1, 2]  # every revision is kept

    restored = ok(call(service, "annotator", "POST", f"/api/tracks/{gone['id']}/restore"))
    assert restored["deleted_at"] is None
    for field in ("revision", "keyframes", "points", "occluded", "tag"):
        assert restored[field] == edited[field], field
    assert _ids(service, "annotator", tracks_url) == [keep["id"], gone["id"]]
    twice = call(service, "annotator", "POST", f"/api/tracks/{gone['id']}/restore")
    assert twice.status_code == 409 and "not deleted" in twice.json()["detail"]


def test_who_may_delete_and_restore(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    add_user(service, "carol", "annotator")
    draft = new_track(service, "annotator", vid)
    for who in ("carol", "reviewer"):  # not theirs
        refused = call(service, who, "DELETE", f"/api/tracks/{draft['id']}")
        assert refused.status_code == 403 and "author or a lead" in refused.json()["detail"]
    submitted = new_track(service, "annotator", vid)
    ok(call(service, "annotator", "POST", f"/api/tracks/{submitted['id']}/submit"))
    late = call(service, "annotator", "DELETE", f"/api/tracks/{submitted['id']}")
    assert late.status_code == 409 and "only a lead" in late.json()["detail"]
    assert call(service, "lead", "DELETE", f"/api/tracks/{submitted['id']}").status_code == 204
    # Its review task is out of the queue with it, and back when it is restored.
    assert claim(service, "reviewer", "review") is None
    tasks = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/tasks"))
    assert not [t for t in tasks if t["track_id"] == submitted["id"]]
    refused = call(service, "annotator", "POST", f"/api/tracks/{submitted['id']}/restore")
    assert refused.status_code == 403 and "whoever deleted" in refused.json()["detail"]
    ok(call(service, "lead", "POST", f"/api/tracks/{submitted['id']}/restore"))
    review = claim(service, "reviewer", "review")
    assert review is not None and review["track_id"] == submitted["id"]


def test_deleted_tracks_are_out_of_exports_statistics_and_the_dashboard(
    service: LiveServer, video: dict, tmp_path: Path
) -> None:
    vid = video["id"]
    kept = new_track(service, "annotator", vid)
    gone = new_track(service, "annotator", vid)
    empty = new_track(service, "annotator", vid, keyframes=[])  # all its keyframes deleted
    ok(call(service, "annotator", "DELETE", f"/api/tracks/{gone['id']}"), 204)

    done, path = export(service, tmp_path, format="tapvid-davis", tracks="all")
    assert done["summary"]["tracks"] == 1  # neither the deleted nor the never-visible one
    [(_, _, points, _)] = read_dataset(path, "tapvid-davis")
    assert points.shape[0] == 1
    stats = ok(
        call(
            service, "lead", "GET", f"/api/projects/{service.project_id}/stats",
            params={"tracks": "all"},
        )
    )  # fmt: skip
    assert stats["per_video"][0]["track_ids"] == [kept["id"]]
    board = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/dashboard"))
    [row] = [v for v in board["videos"] if v["video_id"] == vid]
    assert row["tracks"]["draft"] == 2, row  # kept and the empty draft; not the deleted one
    assert empty["occluded"] == [True] * video["n_frames"]


def test_a_track_visible_on_no_frame_is_neither_submitted_nor_agreed(
    service: LiveServer, video: dict
) -> None:
    settings(service, min_review_rounds=1)
    add_user(service, "bob")
    vid = video["id"]
    empty = new_track(service, "annotator", vid, keyframes=[])
    refused = call(service, "annotator", "POST", f"/api/tracks/{empty['id']}/submit")
    assert refused.status_code == 409 and "not visible on any frame" in refused.json()["detail"]
    assert claim(service, "reviewer", "review") is None

    # A reviewer's correction that removes every keyframe cannot be agreed with either.
    track = new_track(service, "annotator", vid)
    ok(call(service, "annotator", "POST", f"/api/tracks/{track['id']}/submit"))
    assert claim(service, "reviewer", "review")["track_id"] == track["id"]
    correct = {"verdict": "correct", "base_revision": 1, "keyframes": []}
    ok(call(service, "reviewer", "POST", f"/api/tracks/{track['id']}/review", json=correct))
    assert claim(service, "bob", "review")["track_id"] == track["id"]
    agree = {"verdict": "agree", "base_revision": 2}
    refused = call(service, "bob", "POST", f"/api/tracks/{track['id']}/review", json=agree)
    assert refused.status_code == 409 and "not visible on any frame" in refused.json()["detail"]
    assert ok(call(service, "bob", "GET", f"/api/tracks/{track['id']}"))["state"] == "in_review"


def test_deleting_an_object_takes_its_tracks_and_restoring_brings_them_back(
    service: LiveServer, video: dict
) -> None:
    settings(service, points_per_object=1, box_interval=10)
    vid = video["id"]
    boxes = {str(t): [1, 1, 20, 20] for t in (0, 10, 19)}
    obj = ok(
        call(
            service, "annotator", "POST", f"/api/videos/{vid}/objects",
            json={"label": "cup", "boxes": boxes},
        ),
        201,
    )  # fmt: skip
    other = ok(
        call(service, "annotator", "POST", f"/api/videos/{vid}/objects", json={"label": "b"}), 201
    )
    first = new_track(service, "annotator", vid, object_id=obj["id"])
    earlier = new_track(service, "annotator", vid, object_id=obj["id"])
    ok(call(service, "annotator", "DELETE", f"/api/tracks/{earlier['id']}"), 204)

    refused = call(service, "reviewer", "DELETE", f"/api/objects/{obj['id']}")
    assert refused.status_code == 403 and "author or a lead" in refused.json()["detail"]
    ok(call(service, "annotator", "DELETE", f"/api/objects/{obj['id']}"), 204)
    assert _ids(service, "annotator", f"/api/videos/{vid}/objects") == [other["id"]]
    assert _ids(service, "annotator", f"/api/videos/{vid}/tracks") == []
    assert _ids(service, "lead", f"/api/videos/{vid}/objects", deleted=True) == [obj["id"]]
    edit = call(
        service, "annotator", "PUT", f"/api/objects/{obj['id']}",
        json={"base_revision": 1, "label": "mug"},
    )  # fmt: skip
    assert edit.status_code == 404
    orphan = call(
        service, "annotator", "POST", f"/api/videos/{vid}/tracks",
        json={"keyframes": TRACK, "object_id": obj["id"]},
    )  # fmt: skip
    assert orphan.status_code == 422
    blocked = call(service, "annotator", "POST", f"/api/tracks/{first['id']}/restore")
    assert blocked.status_code == 409 and "restore the object" in blocked.json()["detail"]

    ok(call(service, "annotator", "POST", f"/api/objects/{obj['id']}/restore"))
    # Back with the track deleted with it; the one deleted on its own before stays deleted.
    assert _ids(service, "annotator", f"/api/videos/{vid}/tracks") == [first["id"]]
    assert _ids(service, "annotator", f"/api/videos/{vid}/objects") == [obj["id"], other["id"]]


def test_an_object_with_a_reviewed_track_needs_a_lead_and_its_tasks_leave_the_queue(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    obj = ok(
        call(service, "annotator", "POST", f"/api/videos/{vid}/objects", json={"label": "a"}), 201
    )
    track = new_track(service, "annotator", vid, object_id=obj["id"])
    ok(call(service, "annotator", "POST", f"/api/tracks/{track['id']}/submit"))
    late = call(service, "annotator", "DELETE", f"/api/objects/{obj['id']}")
    assert late.status_code == 409 and "only a lead" in late.json()["detail"]
    ok(call(service, "lead", "DELETE", f"/api/objects/{obj['id']}"), 204)
    assert claim(service, "reviewer", "review") is None
    ok(call(service, "lead", "POST", f"/api/objects/{obj['id']}/restore"))
    assert claim(service, "reviewer", "review")["track_id"] == track["id"]
