"""Review rounds in Chromium (issue 6): claim the next review task, comment, agree, correct."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from playwright.sync_api import Page, expect

from tests.browser.conftest import HEIGHT, WIDTH, screenshot
from tests.browser.helpers import click_at, go_to, sign_in
from tests.live import LiveServer

FIRST = [
    {"t": 0, "x": 40.0, "y": 40.0, "kind": "ENTER"},
    {"t": 30, "x": 200.0, "y": 60.0, "kind": "EXIT"},
]


def api(live: LiveServer, role: str, method: str, url: str, **kw: Any) -> Any:
    with live.client(role) as client:
        response = client.request(method, url, **kw)
    assert response.status_code in (200, 201), response.text
    return response.json()


def submitted_track(live: LiveServer, video: dict[str, Any]) -> dict[str, Any]:
    track = api(
        live,
        "annotator",
        "POST",
        f"/api/videos/{video['id']}/tracks",
        json={"keyframes": FIRST, "tag": "knee", "interpolation": "linear"},
    )
    return api(live, "annotator", "POST", f"/api/tracks/{track['id']}/submit")


def open_next_review(page: Page, live: LiveServer, video: dict[str, Any], track_id: int) -> None:
    sign_in(page, live, "reviewer")
    page.get_by_test_id("next-review").click()
    expect(page.locator("#annotate-view")).to_have_attribute("data-ready", str(video["id"]))
    expect(page.locator("#review-bar")).to_contain_text(f"Review of track {track_id} r1 · round 1")


def test_claim_a_review_task_comment_and_agree(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    track = submitted_track(live, video)
    assert track["state"] == "in_review"
    open_next_review(page, live, video, track["id"])
    # A review changes the reviewed track only: no pre-labels, no accepting suggestions.
    expect(page.get_by_test_id("prelabel")).to_be_disabled()
    go_to(page, 12)
    comment = page.get_by_test_id("comment-text")
    comment.fill("<i>check</i> the knee here")
    comment.press("Enter")
    expect(page.get_by_test_id("comments")).to_contain_text("frame 12 <i>check</i> the knee here")
    page.get_by_test_id("review-agree").click()
    expect(page.get_by_test_id("review-outcome")).to_have_text("Agreed: track accepted")
    screenshot(page, "review-agreed")

    assert api(live, "annotator", "GET", f"/api/tracks/{track['id']}")["state"] == "accepted"
    [round_] = api(live, "annotator", "GET", f"/api/tracks/{track['id']}/rounds")
    reviewer = api(live, "reviewer", "GET", "/api/me")["id"]
    assert (round_["verdict"], round_["reviewer_id"]) == ("agree", reviewer)
    [saved] = api(live, "annotator", "GET", f"/api/tracks/{track['id']}/comments")
    assert (saved["t"], saved["text"]) == (12, "<i>check</i> the knee here")


def test_correct_in_the_review_view_opens_a_round_for_someone_else(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    track = submitted_track(live, video)
    open_next_review(page, live, video, track["id"])
    go_to(page, 15)
    click_at(page, 0.5, 0.5)  # read-only until Correct: nothing changes
    page.get_by_test_id("review-correct").click()
    expect(page.get_by_test_id("prelabel")).to_be_disabled()  # correcting: still one track
    click_at(page, 0.5, 0.5)
    expect(page.get_by_test_id("save-state")).to_have_attribute("data-state", "pending")
    assert api(live, "annotator", "GET", f"/api/tracks/{track['id']}")["revision"] == 1
    screenshot(page, "review-correcting")
    page.get_by_test_id("review-send").click()
    expect(page.get_by_test_id("review-outcome")).to_have_text(
        "Corrected: round 2 goes to another reviewer"
    )
    expect(page.get_by_test_id("save-state")).to_have_attribute("data-state", "saved")

    saved = api(live, "annotator", "GET", f"/api/tracks/{track['id']}")
    assert (saved["state"], saved["revision"]) == ("in_review", 2)
    [move] = [kf for kf in saved["keyframes"] if kf["t"] == 15]
    assert move["kind"] == "MOVE"
    assert abs(move["x"] - WIDTH / 2) <= 1 and abs(move["y"] - HEIGHT / 2) <= 1
    reviewer = api(live, "reviewer", "GET", "/api/me")["id"]
    rounds = api(live, "annotator", "GET", f"/api/tracks/{track['id']}/rounds")
    assert [(r["verdict"], r["editors"]) for r in rounds] == [
        ("correct", [saved["created_by"]]),
        (None, [reviewer]),
    ]
    assert [kf["t"] for kf in rounds[1]["diff"]["added"]] == [15]

    # The corrector may not review their own correction; the lead may, and agrees.
    page.get_by_test_id("review-next").click()
    expect(page.locator("#toast")).to_contain_text("No review task for you now")
    task = api(live, "lead", "GET", "/api/tasks/next", params={"kind": "review"})
    assert (task["track_id"], task["round"]) == (track["id"], 2)
    out = api(
        live,
        "lead",
        "POST",
        f"/api/tracks/{track['id']}/review",
        json={"verdict": "agree", "base_revision": 2},
    )
    assert out["track"]["state"] == "accepted"


def test_lead_dashboard_shows_progress_and_people(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    track = submitted_track(live, video)
    sign_in(page, live, "lead")
    page.get_by_test_id("dashboard-link").click()
    board = page.get_by_test_id("dashboard")
    expect(board).to_contain_text("Videos")
    row = board.get_by_test_id("dash-videos").locator("tr", has_text=video["name"]).last
    # its stage follows its track (submitted, so in review), though no objects task was done
    expect(row).to_contain_text("review")
    expect(row).to_contain_text("0 / 1")  # accepted of all tracks
    data = api(live, "lead", "GET", f"/api/projects/{live.project_id}/dashboard")
    assert data["progress"]["tracks"]["in_review"] >= 1
    assert any(
        v["video_id"] == video["id"] and v["tracks"]["in_review"] == 1 for v in data["videos"]
    ), track
    screenshot(page, "dashboard")
    with page.expect_download() as download:  # fetched with the token, saved from a Blob
        page.get_by_test_id("csv-videos").click()
    assert download.value.suggested_filename == f"project-{live.project_id}-videos.csv"
    lines = Path(download.value.path()).read_text().splitlines()
    assert lines[0].startswith("video_id,name,stage,")
    assert any(line.startswith(f"{video['id']},{video['name']},review,") for line in lines)
