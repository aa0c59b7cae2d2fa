"""Tracks over HTTP: create, read, edit with revisions, 409 on stale edits, 422 on bad lists."""

from __future__ import annotations

import threading

import pytest

from tests.live import LiveServer


def kf(t: int, x: float, y: float, kind: str = "MOVE") -> dict:
    return {"t": t, "x": x, "y": y, "kind": kind}


TRACK = [kf(2, 10, 10, "ENTER"), kf(6, 18, 14), kf(10, 26, 18, "EXIT"), kf(14, 5, 5, "ENTER")]


def test_create_read_and_dense_points(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        response = client.post(
            f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK, "tag": "left eye"}
        )
        assert response.status_code == 201, response.text
        track = response.json()
        assert (track["revision"], track["tag"], track["state"]) == (1, "left eye", "draft")
        assert track["interpolation"] == "assist"
        points, occluded = track["points"], track["occluded"]
        assert len(points) == len(occluded) == 20
        assert occluded[:2] == [True, True] and points[0] is None
        assert points[2] == [10, 10] and points[4] == [14, 12] and points[10] == [26, 18]
        assert occluded[2:11] == [False] * 9 and occluded[11:14] == [True] * 3
        assert points[14:] == [[5, 5]] * 6 and not any(occluded[14:])  # open segment: held
        assert client.get(f"/api/tracks/{track['id']}").json() == track
        assert client.get(f"/api/videos/{video['id']}/tracks").json() == [track]


def test_edits_make_revisions_and_stale_edits_conflict(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK}).json()
        moved = [*TRACK[:1], kf(6, 20, 16), *TRACK[2:]]
        edit = client.put(
            f"/api/tracks/{track['id']}", json={"base_revision": 1, "keyframes": moved}
        )
        assert edit.status_code == 200, edit.text
        assert edit.json()["revision"] == 2 and edit.json()["points"][6] == [20, 16]
        stale = client.put(
            f"/api/tracks/{track['id']}",
            json={"base_revision": 1, "keyframes": TRACK, "tag": "lost?"},
        )
        assert stale.status_code == 409
        assert "revision 2" in stale.json()["detail"] and "revision 1" in stale.json()["detail"]
        current = client.get(f"/api/tracks/{track['id']}").json()
        assert (
            current["revision"] == 2 and current["tag"] == "" and current["keyframes"][1]["x"] == 20
        )
        revisions = client.get(f"/api/tracks/{track['id']}/revisions").json()
        assert [r["revision"] for r in revisions] == [1, 2]
        assert revisions[0]["keyframes"][1] == kf(6, 18, 14)
        linear = client.put(
            f"/api/tracks/{track['id']}",
            json={"base_revision": 2, "keyframes": moved, "interpolation": "linear"},
        ).json()
        assert linear["interpolation"] == "linear" and linear["revision"] == 3


def test_concurrent_edits_lose_nothing(service: LiveServer, video: dict) -> None:
    """Many writers race from the same base: exactly one wins, the rest get 409."""
    with service.client("reviewer") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK}).json()
    results: list[int] = []

    def edit(i: int) -> None:
        body = {"base_revision": 1, "keyframes": [kf(3, i, i, "ENTER")], "tag": f"w{i}"}
        with service.client("reviewer") as client:
            results.append(client.put(f"/api/tracks/{track['id']}", json=body).status_code)

    threads = [threading.Thread(target=edit, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(results) == [200] + [409] * 7
    with service.client("reviewer") as client:
        final = client.get(f"/api/tracks/{track['id']}").json()
        revisions = client.get(f"/api/tracks/{track['id']}/revisions").json()
    assert final["revision"] == 2 and len(revisions) == 2
    assert revisions[1]["tag"] == final["tag"] and final["keyframes"][0]["x"] == int(
        final["tag"][1:]
    )


@pytest.mark.parametrize(
    ("keyframes", "message"),
    [
        ([kf(2, 1, 1, "MOVE")], "keyframe 0: MOVE at t=2 is outside a segment"),
        ([kf(2, 1, 1, "EXIT")], "keyframe 0: EXIT at t=2 is outside a segment"),
        ([kf(1, 1, 1, "ENTER"), kf(3, 1, 1, "ENTER")], "keyframe 1: ENTER at t=3 while"),
        ([kf(1, 1, 1, "ENTER"), kf(4, 1, 1, "EXIT"), kf(6, 1, 1)], "keyframe 2: MOVE at t=6"),
        (
            [kf(1, 1, 1, "ENTER"), kf(3, 1, 1), kf(3, 2, 2)],
            "keyframe 2: MOVE at t=3 is on the same",
        ),
        ([kf(1, 1, 1, "ENTER"), kf(20, 1, 1)], "keyframe 1: frame t=20 is outside the video"),
        ([kf(-1, 1, 1, "ENTER")], "keyframe 0: frame t=-1 is outside"),
        ([kf(1, 64.5, 1, "ENTER")], "keyframe 0: point (64.5, 1.0) is outside the image"),
        ([kf(1, 1, -0.1, "ENTER")], "keyframe 0: point (1.0, -0.1) is outside the image"),
        ([{"t": 1, "x": 1, "kind": "ENTER"}], "keyframe 0: missing y"),
        ([{"t": 1.5, "x": 1, "y": 1, "kind": "ENTER"}], "keyframe 0: t must be an integer"),
        ([{"t": 1, "x": "a", "y": 1, "kind": "ENTER"}], "keyframe 0: x must be a finite number"),
        ([kf(1, 1, 1, "JUMP")], "keyframe 0: kind must be one of ENTER, MOVE, EXIT"),
    ],
)
def test_invalid_keyframes_are_422_and_store_nothing(
    service: LiveServer, video: dict, keyframes: list, message: str
) -> None:
    with service.client("annotator") as client:
        response = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes})
        assert response.status_code == 422
        assert message in response.json()["detail"], response.json()["detail"]
        assert client.get(f"/api/videos/{video['id']}/tracks").json() == []
        preview = client.post(
            f"/api/videos/{video['id']}/interpolate", json={"keyframes": keyframes}
        )
        assert preview.status_code == 422


def test_bad_update_changes_nothing(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK}).json()
        bad = client.put(
            f"/api/tracks/{track['id']}", json={"base_revision": 1, "keyframes": [kf(2, 1, 1)]}
        )
        assert bad.status_code == 422
        unknown = client.put(
            f"/api/tracks/{track['id']}",
            json={"base_revision": 1, "keyframes": TRACK, "interpolation": "cubic"},
        )
        assert unknown.status_code == 422 and "interpolation" in unknown.json()["detail"]
        assert client.get(f"/api/tracks/{track['id']}").json() == track
        assert (
            client.put("/api/tracks/999", json={"base_revision": 1, "keyframes": []}).status_code
            == 404
        )


def test_one_frame_segment_and_reopened_track(service: LiveServer, video: dict) -> None:
    keyframes = [kf(3, 7, 7, "EXIT"), kf(3, 7, 7, "ENTER"), kf(8, 9, 9, "ENTER")]  # any order
    with service.client("annotator") as client:
        track = client.post(
            f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes}
        ).json()
    assert [k["kind"] for k in track["keyframes"]] == ["ENTER", "EXIT", "ENTER"]
    assert [not o for o in track["occluded"]].count(True) == 1 + 12
    assert track["points"][3] == [7, 7] and track["points"][4] is None


def test_interpolate_preview_saves_nothing(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        preview = client.post(
            f"/api/videos/{video['id']}/interpolate",
            json={"keyframes": TRACK[:3], "interpolation": "linear"},
        ).json()
        assert preview["points"][4] == [14, 12] and preview["method"] == "linear"
        assert preview["note"] is None
        assisted = client.post(
            f"/api/videos/{video['id']}/interpolate", json={"keyframes": TRACK[:3]}
        )
        assert "not available" in assisted.json()["note"]  # flow not computed: says so
        assert client.get(f"/api/videos/{video['id']}/tracks").json() == []


def test_annotators_edit_only_their_own_tracks(service: LiveServer, video: dict) -> None:
    with service.client("reviewer") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK}).json()
    body = {"base_revision": 1, "keyframes": TRACK[:3]}
    with service.client("annotator") as client:
        response = client.put(f"/api/tracks/{track['id']}", json=body)
        assert response.status_code == 403 and "own tracks" in response.json()["detail"]
    with service.client("lead") as client:
        assert client.put(f"/api/tracks/{track['id']}", json=body).status_code == 200


def test_objects_with_boxes(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        created = client.post(
            f"/api/videos/{video['id']}/objects",
            json={"label": "dog", "boxes": {"0": [1, 2, 30, 40], "10": [5, 5, 35, 45]}},
        )
        assert created.status_code == 201, created.text
        obj = created.json()
        assert obj["boxes"] == {"0": [1, 2, 30, 40], "10": [5, 5, 35, 45]}
        bad = client.post(
            f"/api/videos/{video['id']}/objects", json={"label": "x", "boxes": {"0": [9, 2, 3, 40]}}
        )
        assert bad.status_code == 422 and "box at frame 0" in bad.json()["detail"]
        edit = client.put(f"/api/objects/{obj['id']}", json={"base_revision": 1, "label": "cat"})
        assert edit.json()["revision"] == 2 and edit.json()["label"] == "cat"
        stale = client.put(f"/api/objects/{obj['id']}", json={"base_revision": 1, "label": "cow"})
        assert stale.status_code == 409
        track = client.post(
            f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK, "object_id": obj["id"]}
        )
        assert track.json()["object_id"] == obj["id"]
        wrong = client.post(
            f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK, "object_id": 999}
        )
        assert wrong.status_code == 422


def test_hints_wait_for_the_flow(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": TRACK})
        hints = client.get(f"/api/tracks/{track.json()['id']}/hints").json()
    assert hints == {
        "doubt": [None] * 20,
        "next_click": None,
        "exits": [],
        "note": "the video's flow is not ready yet",
    }
