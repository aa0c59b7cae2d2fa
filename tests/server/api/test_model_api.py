"""TAP-Net in the service over HTTP (SQLite and PostgreSQL): pre-label jobs, suggestions and
accepting them, scores of submitted tracks, and the review queue ordered by the score.

The jobs run the shipped checkpoint for real. It is weak, so these tests check what the
service promises (provenance, shapes, a track that reproduces the suggestion, the contract
of the score) rather than where the model puts the points.
"""

from __future__ import annotations

import hashlib
import time
from typing import Any

import numpy as np
from sqlalchemy import func, select, update

from model.checkpoint import DEFAULT_CHECKPOINT
from server.db.models import Job, ReviewRound, Suggestion, TrackScore
from server.services import scores
from server.services.prelabels import ACCEPT_TOLERANCE_PX, visibility_of
from server.services.scores import enqueue_score
from tests.live import LiveServer

SHA = hashlib.sha256(DEFAULT_CHECKPOINT.read_bytes()).hexdigest()
MODEL = "two-stage:tapnet:tapnet_small"


def call(service: LiveServer, who: str, method: str, url: str, **kw: Any) -> Any:
    with service.client(who) as client:
        return client.request(method, url, **kw)


def ok(response: Any, status: int = 200) -> Any:
    assert response.status_code == status, response.text
    return response.json()


def wait_job(service: LiveServer, job_id: int, timeout: float = 120) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        job = ok(call(service, "annotator", "GET", f"/api/jobs/{job_id}"))
        if job["status"] in ("done", "failed") or time.monotonic() > deadline:
            return job
        time.sleep(0.1)


def wait_score(service: LiveServer, track_id: int, timeout: float = 120) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        response = call(service, "reviewer", "GET", f"/api/tracks/{track_id}/score")
        if response.status_code == 200 or time.monotonic() > deadline:
            return ok(response)
        assert response.status_code == 404, response.text
        time.sleep(0.1)


def test_prelabels_become_suggestions_and_an_accepted_one_a_track(
    service: LiveServer, video: dict
) -> None:
    vid, n = video["id"], video["n_frames"]
    points = [{"t": 0, "x": 20.0, "y": 15.0}, {"t": 7, "x": 40.5, "y": 30.25}]
    out = ok(
        call(service, "annotator", "POST", f"/api/videos/{vid}/prelabels", json={"points": points}),
        202,
    )
    assert out["job"]["kind"] == "prelabel" and out["job"]["status"] in ("queued", "running")
    assert [{k: q[k] for k in ("t", "x", "y")} for q in out["queries"]] == points
    job = wait_job(service, out["job"]["id"])
    assert (job["status"], job["progress"], job["error"]) == ("done", 1.0, None), job

    suggestions = ok(call(service, "annotator", "GET", f"/api/videos/{vid}/suggestions"))
    annotator = ok(call(service, "annotator", "GET", "/api/me"))["id"]
    assert len(suggestions) == 2
    for s, q in zip(suggestions, points, strict=True):
        assert s["model"] == MODEL and s["checkpoint_sha256"] == SHA
        assert s["created_by"] == annotator and s["job_id"] == job["id"]
        assert s["status"] == "open" and s["track_id"] is None and s["query"] == q
        assert len(s["points"]) == len(s["occluded"]) == len(s["confidence"]) == n
        for p, o, c in zip(s["points"], s["occluded"], s["confidence"], strict=True):
            assert (p is None) == o and 0 <= c <= 1 and (c < 0.5) == o
            assert p is None or (0 <= p[0] <= video["width"] and 0 <= p[1] <= video["height"])
    # Machine-made: no human track exists until someone accepts a suggestion.
    assert ok(call(service, "annotator", "GET", f"/api/videos/{vid}/tracks")) == []

    chosen = max(suggestions, key=lambda s: sum(p is not None for p in s["points"]))
    assert any(p is not None for p in chosen["points"])
    accept = f"/api/suggestions/{chosen['id']}/accept"
    wrong = call(service, "annotator", "POST", accept, json={"object_id": 999})
    assert wrong.status_code == 422 and "object 999" in wrong.json()["detail"], wrong.text
    with service.db.read() as session:  # nothing stored: no job, the suggestion still open
        assert session.get(Suggestion, chosen["id"]).status == "open"
        assert session.scalar(select(func.count()).where(Job.kind == "accept")) == 0
    out = ok(call(service, "annotator", "POST", accept, json={}), 202)
    assert out["job"]["kind"] == "accept" and out["suggestion"]["id"] == chosen["id"]
    again = call(service, "annotator", "POST", accept, json={})
    if again.status_code == 202:  # asked again while it runs: the same job
        assert again.json()["job"]["id"] == out["job"]["id"]
    job = wait_job(service, out["job"]["id"])
    assert (job["status"], job["progress"], job["error"]) == ("done", 1.0, None), job
    accepted = ok(call(service, "annotator", "GET", f"/api/suggestions/{chosen['id']}"))
    assert accepted["status"] == "accepted" and accepted["accepted_by"] == annotator
    track = ok(call(service, "annotator", "GET", f"/api/tracks/{accepted['track_id']}"))
    assert track["provenance"] == {
        "suggestion_id": chosen["id"],
        "model": MODEL,
        "checkpoint_sha256": SHA,
    }
    assert (track["state"], track["revision"], track["created_by"]) == ("draft", 1, annotator)
    # The tracker's visibility (flickers shorter than MIN_RUN frames ignored) and, where it
    # sees the point, its positions within the tolerance at 256x256 scale.
    query_t = chosen["query"]["t"]
    visible = visibility_of(np.array(chosen["occluded"]), query_t)
    assert track["occluded"] == (~visible).tolist()
    scale = np.array([256 / video["width"], 256 / video["height"]])
    for t, (p, q) in enumerate(zip(track["points"], chosen["points"], strict=True)):
        if q is not None and p is not None:
            assert np.hypot(*((np.subtract(p, q)) * scale)) <= ACCEPT_TOLERANCE_PX + 1e-6, t
    kinds = [k["kind"] for k in track["keyframes"]]
    assert kinds[0] == "ENTER" and len(kinds) <= n
    first_enter = track["keyframes"][0]["t"]
    assert first_enter >= query_t or not chosen["occluded"][first_enter]
    assert any(
        (k["t"], k["x"], k["y"]) == (query_t, chosen["query"]["x"], chosen["query"]["y"])
        for k in track["keyframes"]
    )  # the clicked point itself
    done = call(service, "annotator", "POST", accept, json={})
    assert done.status_code == 409 and f"as track {track['id']}" in done.json()["detail"]
    listed = ok(
        call(
            service,
            "annotator",
            "GET",
            f"/api/videos/{vid}/suggestions",
            params={"status": "accepted"},
        )
    )
    assert [(s["id"], s["track_id"]) for s in listed] == [(chosen["id"], track["id"])]

    # Corrections work as on any track: a new revision from edited keyframes.
    keyframes = track["keyframes"]
    first = dict(keyframes[0], x=min(keyframes[0]["x"] + 2, video["width"] - 1))
    edited = ok(
        call(
            service,
            "annotator",
            "PUT",
            f"/api/tracks/{track['id']}",
            json={"base_revision": 1, "keyframes": [first, *keyframes[1:]]},
        )
    )
    assert edited["revision"] == 2 and edited["provenance"] == track["provenance"]


def test_prelabels_sample_points_inside_the_stage_one_boxes(
    service: LiveServer, video: dict
) -> None:
    vid = video["id"]
    boxes = {"0": [10.0, 8.0, 30.0, 20.0], "19": [30.0, 20.0, 50.0, 40.0]}
    obj = ok(
        call(
            service,
            "annotator",
            "POST",
            f"/api/videos/{vid}/objects",
            json={"label": "car", "boxes": boxes},
        ),
        201,
    )
    out = ok(
        call(
            service, "lead", "POST", f"/api/videos/{vid}/prelabels", json={"points_per_object": 3}
        ),
        202,
    )
    queries = out["queries"]
    assert [q["t"] for q in queries] == [0, 19, 0] and {q["object_id"] for q in queries} == {
        obj["id"]
    }
    for q in queries:
        x0, y0, x1, y1 = boxes[str(q["t"])]
        assert x0 <= q["x"] <= x1 and y0 <= q["y"] <= y1
    assert wait_job(service, out["job"]["id"])["status"] == "done"
    suggestions = ok(call(service, "annotator", "GET", f"/api/videos/{vid}/suggestions"))
    assert [s["object_id"] for s in suggestions] == [obj["id"]] * 3
    # The same seed samples the same points.
    again = ok(
        call(
            service, "lead", "POST", f"/api/videos/{vid}/prelabels", json={"points_per_object": 3}
        ),
        202,
    )
    assert again["queries"] == queries


def test_bad_prelabel_requests_are_4xx_and_store_nothing(service: LiveServer, video: dict) -> None:
    vid = video["id"]
    url = f"/api/videos/{vid}/prelabels"
    cases = [
        ({"points": [{"t": 20, "x": 1, "y": 1}]}, 422, "points.0: frame t=20 is outside"),
        (
            {"points": [{"t": 0, "x": 1, "y": 1}, {"t": 0, "x": 65, "y": 1}]},
            422,
            "points.1: (65.0, 1.0) is outside the image",
        ),
        (
            {"points": [{"t": 0, "x": 1, "y": 1, "object_id": 999}]},
            422,
            "object 999 is not an object",
        ),
        ({"points": [{"t": 0, "x": 1, "y": 1}], "points_per_object": 2}, 422, "not both"),
        ({"points": []}, 422, "points"),
        ({"points_per_object": 0}, 422, "points_per_object"),
        ({"colour": "red"}, 422, "colour"),
        ({}, 409, "has no objects with stage-1 boxes"),
        ({"object_ids": [999]}, 422, "object 999 is not an object"),
    ]
    for body, status, words in cases:
        response = call(service, "annotator", "POST", url, json=body)
        assert response.status_code == status, (body, response.text)
        assert words in response.json()["detail"], (body, response.text)
    missing = call(
        service, "annotator", "POST", "/api/videos/999/prelabels", json={"points_per_object": 1}
    )
    assert missing.status_code == 404
    assert call(service, "annotator", "GET", "/api/jobs/999").status_code == 404
    with service.db.read() as session:  # the video's ingest job: a lead's business
        ingest = session.scalar(select(Job.id).where(Job.kind == "ingest"))
    refused = call(service, "annotator", "GET", f"/api/jobs/{ingest}")
    assert refused.status_code == 403 and "only leads" in refused.json()["detail"]
    assert ok(call(service, "lead", "GET", f"/api/jobs/{ingest}"))["kind"] == "ingest"
    assert (
        call(service, "annotator", "POST", "/api/suggestions/999/accept", json={}).status_code
        == 404
    )
    bad_accept = call(
        service, "annotator", "POST", "/api/suggestions/999/accept", json={"interpolation": "cubic"}
    )
    assert bad_accept.status_code == 404  # the suggestion's project is looked up first
    with service.db.read() as session:
        assert session.scalar(select(func.count()).select_from(Suggestion)) == 0
        assert session.scalar(select(func.count()).where(Job.kind == "prelabel")) == 0


TRACK = [
    {"t": 0, "x": 10.0, "y": 12.0, "kind": "ENTER"},
    {"t": 10, "x": 30.0, "y": 20.0, "kind": "MOVE"},
    {"t": 16, "x": 50.0, "y": 30.0, "kind": "EXIT"},
]


def submitted_track(service: LiveServer, video_id: int) -> dict[str, Any]:
    track = ok(
        call(
            service,
            "annotator",
            "POST",
            f"/api/videos/{video_id}/tracks",
            json={"keyframes": TRACK, "interpolation": "linear"},
        ),
        201,
    )
    assert call(service, "reviewer", "GET", f"/api/tracks/{track['id']}/score").status_code == 404
    assert track["score"] is None
    return ok(call(service, "annotator", "POST", f"/api/tracks/{track['id']}/submit"))


def test_a_submitted_track_is_scored_and_reviews_can_go_most_suspicious_first(
    service: LiveServer, video: dict
) -> None:
    n = video["n_frames"]
    older, newer = submitted_track(service, video["id"]), submitted_track(service, video["id"])
    score = wait_score(service, older["id"])
    assert set(score) == {
        "track_id",
        "revision",
        "score",
        "suspicious_frames",
        "per_frame_distance",
        "model",
        "checkpoint_sha256",
    }
    assert (score["track_id"], score["revision"]) == (older["id"], 1)
    # The track says it has a score, so a client knows to ask for it.
    assert (
        ok(call(service, "reviewer", "GET", f"/api/tracks/{older['id']}"))["score"]
        == score["score"]
    )
    # Made from the video's frames and, the flow being off in these tests, flow of its own.
    assert (score["model"], score["checkpoint_sha256"]) == (f"{scores.MODEL}@256", None)
    assert 0.0 <= score["score"] <= 1.0 and len(score["per_frame_distance"]) == n
    for t, d in enumerate(score["per_frame_distance"]):
        assert d is None or (d >= 0 and older["points"][t] is not None), t
    assert all(isinstance(t, int) and 0 <= t < n for t in score["suspicious_frames"])
    # The track keeps up with the bright square (2 px a frame) only in x, sliding down it, and
    # then leaves it for the still gradient: the flow disagrees with it.
    assert score["score"] >= 0.5 and score["suspicious_frames"]
    assert (
        call(
            service, "reviewer", "GET", f"/api/tracks/{older['id']}/score", params={"revision": 2}
        ).status_code
        == 404
    )
    assert call(service, "reviewer", "GET", "/api/tracks/999/score").status_code == 404
    wait_score(service, newer["id"])

    # Scores of 0.2 (older) and 0.9 (newer): submit order by default, most suspicious first
    # once the project asks for it.
    with service.db.write() as session:
        for track_id, value in ((older["id"], 0.2), (newer["id"], 0.9)):
            session.execute(
                update(TrackScore).where(TrackScore.track_id == track_id).values(score=value)
            )
        session.commit()
    project = f"/api/projects/{service.project_id}"
    assert ok(call(service, "lead", "GET", project))["review_order"] == "submitted"
    first = ok(call(service, "reviewer", "GET", "/api/tasks/next", params={"kind": "review"}))
    assert first["track_id"] == older["id"]
    ok(call(service, "reviewer", "POST", f"/api/tasks/{first['id']}/release"))
    patched = ok(call(service, "lead", "PATCH", project, json={"review_order": "model_score"}))
    assert patched["review_order"] == "model_score"
    first = ok(call(service, "reviewer", "GET", "/api/tasks/next", params={"kind": "review"}))
    assert first["track_id"] == newer["id"]
    bad = call(service, "lead", "PATCH", project, json={"review_order": "random"})
    assert bad.status_code == 422 and "review_order" in bad.json()["detail"]


def test_a_revision_is_scored_once_however_many_rounds_ask(
    service: LiveServer, video: dict
) -> None:
    track = submitted_track(service, video["id"])
    with service.db.write() as session:  # two more rounds of the same revision ask again
        round_ = session.scalars(
            select(ReviewRound).where(ReviewRound.track_id == track["id"])
        ).one()
        enqueue_score(session, round_=round_, user_id=None)
        enqueue_score(session, round_=round_, user_id=None)
        session.commit()
    wait_score(service, track["id"])
    with service.db.read() as session:
        payloads = session.scalars(select(Job.payload).where(Job.kind == "score")).all()
    assert [p["revision"] for p in payloads if p["track_id"] == track["id"]] == [1]
