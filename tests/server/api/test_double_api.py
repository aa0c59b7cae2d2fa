"""Double annotation for agreement over HTTP (issue 6, item 4), on SQLite and PostgreSQL: a
lead marks a video, someone who has not seen the first round tracks its query points blind,
and the agreement report scores the second annotation against the first."""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import partial
from typing import Any

import httpx
import pytest

from tests.live import LiveServer
from tests.server.api.calls import add_user, call, claim, new_track, ok

A1 = [
    {"t": 0, "x": 10.0, "y": 10.0, "kind": "ENTER"},
    {"t": 19, "x": 30.0, "y": 30.0, "kind": "EXIT"},
]
A2 = [
    {"t": 0, "x": 40.0, "y": 20.0, "kind": "ENTER"},
    {"t": 19, "x": 40.0, "y": 20.0, "kind": "EXIT"},
]
# 1.5 px to the right of A2 from frame 1 on: 1.5 * 256 / 64 = 6 px at 256x256.
B2 = [
    {"t": 0, "x": 40.0, "y": 20.0, "kind": "ENTER"},
    {"t": 1, "x": 41.5, "y": 20.0, "kind": "MOVE"},
    {"t": 19, "x": 41.5, "y": 20.0, "kind": "EXIT"},
]


def ids(tracks: list[dict[str, Any]]) -> list[int]:
    return [t["id"] for t in tracks]


def test_double_annotation_is_blind_and_gives_the_agreement_report(
    service: LiveServer, video: dict
) -> None:
    vid, pid = video["id"], service.project_id
    add_user(service, "carol", role="annotator")
    add_user(service, "dave")  # a reviewer: could otherwise claim the first round's reviews

    # The first round: the annotator's two tracks; the reviewer agrees with the first.
    a1 = new_track(service, "annotator", vid, keyframes=A1)
    a2 = new_track(service, "annotator", vid, keyframes=A2)
    ok(call(service, "annotator", "POST", f"/api/tracks/{a1['id']}/submit"))
    ok(call(service, "annotator", "POST", f"/api/tracks/{a2['id']}/submit"))
    task = claim(service, "reviewer", "review")
    assert task is not None
    body = {"verdict": "agree", "base_revision": 1}
    ok(call(service, "reviewer", "POST", f"/api/tracks/{task['track_id']}/review", json=body))

    assert ok(call(service, "lead", "GET", f"/api/projects/{pid}/agreement"))["videos"] == []
    marked = ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    assert [(q["track_id"], q["t"], q["x"], q["y"]) for q in marked["queries"]] == [
        (a1["id"], 0, 10.0, 10.0),
        (a2["id"], 0, 40.0, 20.0),
    ]
    again = call(service, "lead", "POST", f"/api/videos/{vid}/double")
    assert again.status_code == 409 and "already" in again.json()["detail"]

    # Never the first annotator, nor the first round's reviewer.
    assert claim(service, "annotator", "double") is None
    assert claim(service, "reviewer", "double") is None
    refused = call(
        service,
        "lead",
        "POST",
        f"/api/tasks/{marked['task_id']}/assign",
        json={"user_id": a1["created_by"]},
    )
    assert refused.status_code == 409 and "has not seen it" in refused.json()["detail"]

    # carol claims it, gets one track per query point, then lets it go: dave's are new.
    held = claim(service, "carol", "double")
    assert held is not None and (held["kind"], held["video_id"]) == ("double", vid)
    carols = ok(call(service, "carol", "GET", f"/api/videos/{vid}/tracks"))
    assert [t["keyframes"] for t in carols] == [A1[:1], A2[:1]]
    ok(call(service, "carol", "POST", f"/api/tasks/{held['id']}/release"))
    assert claim(service, "dave", "double")["id"] == held["id"]
    b1, b2 = ok(call(service, "dave", "GET", f"/api/videos/{vid}/tracks"))
    assert (b1["keyframes"], b2["keyframes"]) == (A1[:1], A2[:1])
    dave_id = b1["created_by"]
    assert {b1["created_by"], b2["created_by"]} == {dave_id} != {carols[0]["created_by"]}
    everything = ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))
    assert carols[0]["created_by"] not in {t["created_by"] for t in everything}, "carol's: gone"

    # Blind: dave sees none of the first round's tracks, on any endpoint.
    for url in ("", "/revisions", "/rounds", "/comments"):
        hidden = call(service, "dave", "GET", f"/api/tracks/{a1['id']}{url}")
        assert hidden.status_code == 403 and "hidden from you" in hidden.json()["detail"]
    put = {"base_revision": 1, "keyframes": A1}
    assert call(service, "dave", "PUT", f"/api/tracks/{a1['id']}", json=put).status_code == 403
    extra = call(service, "dave", "POST", f"/api/videos/{vid}/tracks", json={"keyframes": A1})
    assert extra.status_code == 409 and "independently" in extra.json()["detail"]
    # ... nor does anyone but a lead see dave's.
    assert ids(ok(call(service, "annotator", "GET", f"/api/videos/{vid}/tracks"))) == ids([a1, a2])
    assert call(service, "reviewer", "GET", f"/api/tracks/{b1['id']}").status_code == 403
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 4

    # A reviewer who tracks blind gets no review of that video's first round.
    assert claim(service, "dave", "review") is None
    tasks = ok(call(service, "lead", "GET", f"/api/projects/{pid}/tasks"))
    [review] = [t for t in tasks if t["kind"] == "review" and t["state"] == "open"]
    assert review["track_id"] == a2["id"]
    refused = call(
        service, "lead", "POST", f"/api/tasks/{review['id']}/assign", json={"user_id": dave_id}
    )
    assert refused.status_code == 409 and "independently" in refused.json()["detail"]

    # dave tracks both points; second tracks are never submitted to review.
    for track, keyframes in ((b1, A1), (b2, B2)):
        body = {"base_revision": 1, "keyframes": keyframes, "interpolation": "linear"}
        ok(call(service, "dave", "PUT", f"/api/tracks/{track['id']}", json=body))
    refused = call(service, "dave", "POST", f"/api/tracks/{b1['id']}/submit")
    assert refused.status_code == 409 and "never reviewed" in refused.json()["detail"]
    report = ok(call(service, "lead", "GET", f"/api/projects/{pid}/agreement"))
    [row] = report["videos"]
    assert (row["status"], row["metrics"], report["pooled"]) == ("annotating", None, None)
    assert call(service, "carol", "POST", f"/api/tasks/{held['id']}/complete").status_code == 409
    assert ok(call(service, "dave", "POST", f"/api/tasks/{held['id']}/complete"))["state"] == "done"

    # Frames 1..19 of both points count: point 1 agrees exactly, point 2 is 6 px off.
    report = ok(call(service, "lead", "GET", f"/api/projects/{pid}/agreement"))
    [row] = report["videos"]
    assert (row["status"], row["second_annotator"], row["queries"]) == ("done", "dave", 2)
    assert row["first_annotators"] == ["annotator", "reviewer"]
    assert row["first_round_accepted"] == 1  # a2 is still in review
    expected = {
        "occlusion_accuracy": 1.0,
        "pts_within_1": 0.5,
        "pts_within_2": 0.5,
        "pts_within_4": 0.5,
        "pts_within_8": 1.0,
        "pts_within_16": 1.0,
        "average_pts_within_thresh": 0.7,
    }
    assert row["metrics"] == pytest.approx(expected)
    assert report["pooled"] == pytest.approx(expected) and report["pooled_videos"] == 1

    board = ok(call(service, "lead", "GET", f"/api/projects/{pid}/dashboard"))
    [progress] = board["videos"]  # the second tracks are not the video's (never submitted)
    assert progress["tracks"] == {"draft": 0, "in_review": 1, "accepted": 1}
    [dave] = [u for u in board["users"] if u["username"] == "dave"]
    assert (dave["tasks_done"], dave["tracks_created"], dave["revisions_saved"]) == (1, 2, 4)

    # Datasets hold the first round only: the second annotation repeats its points.
    stats = ok(call(service, "lead", "GET", f"/api/projects/{pid}/stats", params={"tracks": "all"}))
    assert stats["points"] == 2

    # Done: dave may see the first round now; the others still never see dave's tracks.
    assert call(service, "dave", "GET", f"/api/tracks/{a1['id']}").status_code == 200
    assert call(service, "annotator", "GET", f"/api/tracks/{b2['id']}").status_code == 403
    # ... and the second annotation is frozen: neither dave nor a lead may bend it now.
    body = {"base_revision": 2, "keyframes": A1, "interpolation": "linear"}
    for who in ("dave", "lead"):
        frozen = call(service, who, "PUT", f"/api/tracks/{b1['id']}", json=body)
        assert frozen.status_code == 409 and "second annotation" in frozen.json()["detail"]


def test_marking_needs_a_first_round(service: LiveServer, video: dict) -> None:
    refused = call(service, "lead", "POST", f"/api/videos/{video['id']}/double")
    assert refused.status_code == 409 and "ENTER" in refused.json()["detail"]
    assert call(service, "lead", "POST", "/api/videos/999999/double").status_code == 404
    tasks = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/tasks"))
    assert not [t for t in tasks if t["kind"] == "double"], "nothing stored"


def test_parallel_claims_give_the_double_task_to_one_person_with_one_set_of_tracks(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    names = ["p0", "p1", "p2", "p0", "p0", "p1"]  # some claim twice at once
    for name in sorted(set(names)):
        add_user(service, name, role="annotator")
    barrier = threading.Barrier(len(names))
    got: list[tuple[str, int | None]] = []

    def take(name: str) -> None:
        barrier.wait()
        task = claim(service, name, "double")
        got.append((name, task["id"] if task else None))

    threads = [threading.Thread(target=take, args=(name,)) for name in names]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    holders = {name for name, task_id in got if task_id is not None}
    assert len(holders) == 1, got
    [holder] = holders
    tracks = ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))
    assert len(tracks) == 2, "the first round's track and one second track"
    mine = ok(call(service, holder, "GET", f"/api/videos/{vid}/tracks"))
    assert [t["keyframes"] for t in mine] == [A1[:1]]


def test_a_lead_who_takes_the_double_task_is_blind_too(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    first = new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    task = claim(service, "lead", "double")
    assert task is not None
    [mine] = ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))
    assert mine["keyframes"] == A1[:1] and mine["id"] != first["id"]
    assert call(service, "lead", "GET", f"/api/tracks/{first['id']}").status_code == 403
    pid = service.project_id  # nor through a dataset export or the statistics
    export = call(
        service, "lead", "POST", f"/api/projects/{pid}/exports", json={"format": "tapvid-davis"}
    )
    assert export.status_code == 409 and "independently" in export.json()["detail"]
    assert call(service, "lead", "GET", f"/api/projects/{pid}/stats").status_code == 409
    ok(call(service, "lead", "POST", f"/api/tasks/{task['id']}/complete"))
    assert call(service, "lead", "GET", f"/api/projects/{pid}/stats").status_code == 200
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 2


# --- unmarking ------------------------------------------------------------------------------
def double_tasks(service: LiveServer) -> list[dict[str, Any]]:
    tasks = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/tasks"))
    return [t for t in tasks if t["kind"] == "double"]


def agreement_videos(service: LiveServer) -> list[int]:
    report = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/agreement"))
    return [row["video_id"] for row in report["videos"]]


def unmark(service: LiveServer, who: str, video_id: int, **params: Any) -> httpx.Response:
    return call(service, who, "DELETE", f"/api/videos/{video_id}/double", params=params)


def test_unmarking_an_unclaimed_mark_lets_the_video_be_marked_again(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    first = new_track(service, "annotator", vid, keyframes=A1)
    marked = ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    assert agreement_videos(service) == [vid]

    assert ok(unmark(service, "lead", vid), 204) is None
    assert double_tasks(service) == [] and agreement_videos(service) == []
    assert ids(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == [first["id"]]

    again = ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    assert again["task_id"] != marked["task_id"] and again["queries"] == marked["queries"]
    [task] = double_tasks(service)
    assert (task["id"], task["state"]) == (again["task_id"], "open")
    assert agreement_videos(service) == [vid]


def test_unmarking_what_is_not_marked_is_a_404(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    missing = unmark(service, "lead", vid)
    assert missing.status_code == 404
    assert missing.json()["detail"] == f"video {vid} is not marked for double annotation"
    nowhere = unmark(service, "lead", 999999, discard="true")
    assert nowhere.status_code == 404 and nowhere.json()["detail"] == "video 999999 does not exist"
    new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    ok(unmark(service, "lead", vid), 204)
    twice = unmark(service, "lead", vid)
    assert twice.status_code == 404 and "not marked" in twice.json()["detail"]


def test_only_leads_unmark(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    add_user(service, "carol", role="annotator")
    assert claim(service, "carol", "double") is not None
    before = ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))
    for who in ("annotator", "reviewer", "carol"):
        for params in ({}, {"discard": "true"}):
            refused = unmark(service, who, vid, **params)
            assert refused.status_code == 403, (who, refused.text)
            assert "needs the lead role" in refused.json()["detail"]
    assert ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks")) == before
    [task] = double_tasks(service)
    assert (task["state"], task["assignee"]) == ("claimed", "carol")
    assert agreement_videos(service) == [vid]


def test_unmarking_a_claimed_untouched_task_leaves_its_holder_clear_4xx(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    first = new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    add_user(service, "carol", role="annotator")
    held = claim(service, "carol", "double")
    assert held is not None
    [mine] = ok(call(service, "carol", "GET", f"/api/videos/{vid}/tracks"))

    ok(unmark(service, "lead", vid), 204)  # revision 1 is the query point, nobody's work
    assert ids(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == [first["id"]]
    assert double_tasks(service) == [] and agreement_videos(service) == []

    body = {"base_revision": 1, "keyframes": A1, "interpolation": "linear"}
    save = call(service, "carol", "PUT", f"/api/tracks/{mine['id']}", json=body)
    assert save.status_code == 404 and save.json()["detail"] == f"track {mine['id']} does not exist"
    for action in ("heartbeat", "complete", "release"):
        late = call(service, "carol", "POST", f"/api/tasks/{held['id']}/{action}")
        assert late.status_code == 404, (action, late.text)
        assert late.json()["detail"] == f"task {held['id']} does not exist"
    assert claim(service, "carol", "double") is None


def test_unmarking_work_needs_discard_which_deletes_it(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    new_track(service, "annotator", vid, keyframes=A1)
    new_track(service, "annotator", vid, keyframes=A2)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    add_user(service, "carol", role="annotator")
    held = claim(service, "carol", "double")
    assert held is not None
    b1, b2 = ok(call(service, "carol", "GET", f"/api/videos/{vid}/tracks"))

    # A comment is work too; then a saved edit of the other track.
    comment = {"t": 3, "text": "occluded by the hand here"}
    ok(call(service, "carol", "POST", f"/api/tracks/{b1['id']}/comments", json=comment), 201)
    refused = unmark(service, "lead", vid)
    assert refused.status_code == 409
    assert refused.json()["detail"] == (
        f"1 second track of video {vid} holds work by carol (saved edits or comments); "
        "pass discard=true to delete them with the mark"
    )
    body = {"base_revision": 1, "keyframes": B2, "interpolation": "linear"}
    ok(call(service, "carol", "PUT", f"/api/tracks/{b2['id']}", json=body))
    refused = unmark(service, "lead", vid, discard="false")
    assert refused.status_code == 409
    assert f"2 second tracks of video {vid} hold work by carol" in refused.json()["detail"]

    # Nothing changed: carol goes on.
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 4
    assert ok(call(service, "carol", "POST", f"/api/tasks/{held['id']}/heartbeat"))["id"]
    assert agreement_videos(service) == [vid]

    ok(unmark(service, "lead", vid, discard="true"), 204)
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 2
    for track in (b1, b2):
        for url in ("", "/revisions", "/comments"):
            gone = call(service, "lead", "GET", f"/api/tracks/{track['id']}{url}")
            assert gone.status_code == 404, (url, gone.text)
    assert double_tasks(service) == [] and agreement_videos(service) == []
    body = {"base_revision": 2, "keyframes": B2, "interpolation": "linear"}
    assert call(service, "carol", "PUT", f"/api/tracks/{b2['id']}", json=body).status_code == 404
    assert call(service, "carol", "POST", f"/api/tasks/{held['id']}/complete").status_code == 404
    # ... and carol, no longer blind, sees the first round.
    assert len(ok(call(service, "carol", "GET", f"/api/videos/{vid}/tracks"))) == 2


def test_a_completed_double_annotation_unmarks_only_with_discard(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    new_track(service, "annotator", vid, keyframes=A1)
    ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
    add_user(service, "carol", role="annotator")
    held = claim(service, "carol", "double")
    assert held is not None
    ok(call(service, "carol", "POST", f"/api/tasks/{held['id']}/complete"))  # untouched
    [row] = ok(call(service, "lead", "GET", f"/api/projects/{service.project_id}/agreement"))[
        "videos"
    ]
    assert (row["video_id"], row["status"]) == (vid, "done")

    refused = unmark(service, "lead", vid)
    assert refused.status_code == 409
    assert refused.json()["detail"] == (
        f"the double annotation of video {vid} is complete by carol: unmarking deletes its 1 "
        "second track and removes the video from the agreement report; pass discard=true to "
        "do so"
    )
    assert agreement_videos(service) == [vid]
    ok(unmark(service, "lead", vid, discard="true"), 204)
    assert agreement_videos(service) == [] and double_tasks(service) == []
    assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 1


def race(*requests: Callable[[], httpx.Response]) -> list[int]:
    """Send the requests at the same moment; their status codes, in order."""
    barrier = threading.Barrier(len(requests))
    codes = [0] * len(requests)

    def send(i: int) -> None:
        barrier.wait()
        codes[i] = requests[i]().status_code

    threads = [threading.Thread(target=send, args=(i,)) for i in range(len(requests))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return codes


def test_unmarking_beside_a_save_or_a_claim_loses_nothing(service: LiveServer, video: dict) -> None:
    """A save that lands first is counted (409); one that comes after finds its track gone
    (404); a claim beside an unmark gets the task or nothing, never a 500."""
    vid = video["id"]
    new_track(service, "annotator", vid, keyframes=A1)
    add_user(service, "carol", role="annotator")
    body = {"base_revision": 1, "keyframes": A1, "interpolation": "linear"}
    for _ in range(3):
        ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
        assert claim(service, "carol", "double") is not None
        [mine] = ok(call(service, "carol", "GET", f"/api/videos/{vid}/tracks"))
        save = partial(call, service, "carol", "PUT", f"/api/tracks/{mine['id']}", json=body)
        codes = race(save, partial(unmark, service, "lead", vid))
        assert tuple(codes) in {(200, 409), (404, 204)}, codes
        if codes[1] == 409:
            ok(unmark(service, "lead", vid, discard="true"), 204)

    for _ in range(3):
        ok(call(service, "lead", "POST", f"/api/videos/{vid}/double"), 201)
        take = partial(call, service, "carol", "GET", "/api/tasks/next", params={"kind": "double"})
        claimed, unmarked = race(take, partial(unmark, service, "lead", vid))
        assert claimed in (200, 204, 404) and unmarked == 204, (claimed, unmarked)
        assert double_tasks(service) == []
        assert len(ok(call(service, "lead", "GET", f"/api/videos/{vid}/tracks"))) == 1
