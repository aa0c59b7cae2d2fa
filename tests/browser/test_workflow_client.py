"""The review view's suspicious frames and the task buttons, in Chromium (issue 6)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from playwright.sync_api import Page, expect

from tests.browser.helpers import sign_in
from tests.browser.test_review import api
from tests.live import LiveServer

LINE = [
    {"t": 0, "x": 40.0, "y": 40.0, "kind": "ENTER"},
    {"t": 30, "x": 190.0, "y": 40.0, "kind": "EXIT"},
]
# The same line, but frame 12 is 10 px off it: changed there, and a jerk on 11, 12 and 13.
SPIKE = [
    LINE[0],
    {"t": 11, "x": 95.0, "y": 40.0, "kind": "MOVE"},
    {"t": 12, "x": 100.0, "y": 50.0, "kind": "MOVE"},
    {"t": 13, "x": 105.0, "y": 40.0, "kind": "MOVE"},
    LINE[1],
]


def test_review_marks_suspicious_frames_and_jumps_to_them(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    track = api(
        live,
        "annotator",
        "POST",
        f"/api/videos/{video['id']}/tracks",
        json={"keyframes": LINE, "interpolation": "linear"},
    )
    body = {"base_revision": 1, "keyframes": SPIKE}
    api(live, "annotator", "PUT", f"/api/tracks/{track['id']}", json=body)
    sign_in(page, live, "reviewer")
    page.goto(f"{live.base_url}/#/videos/{video['id']}/review/{track['id']}")
    expect(page.locator("#annotate-view")).to_have_attribute("data-ready", str(video["id"]))
    marks = page.get_by_test_id("suspicious")
    expect(marks).to_have_attribute("data-frames", "11,12,13")
    expect(marks).to_contain_text("3 suspicious frames")
    expect(page.locator("[data-testid=timeline-strip][data-suspicious='11,12,13']")).to_have_count(
        1
    )

    index = page.get_by_test_id("frame-index")
    for expected in ("11", "12", "13"):
        page.keyboard.press("s")
        expect(index).to_have_text(expected)
    page.keyboard.press("s")
    expect(page.locator("#toast")).to_contain_text("No suspicious frame after this one")
    expect(index).to_have_text("13")
    page.keyboard.press("Shift+S")
    expect(index).to_have_text("12")


def test_task_buttons_claim_say_when_there_is_none_and_complete(
    page: Page, live: LiveServer, clip: Path
) -> None:
    project = live.create_project("Task buttons")
    upload = live.upload(clip, project_id=project["id"])
    assert upload.status_code in (201, 202), upload.text
    video = live.wait_video(upload.json()["id"])
    assert video["status"] == "ready", video

    sign_in(page, live, "annotator")
    page.goto(f"{live.base_url}/#/projects/{project['id']}")
    expect(page.locator("#video-heading")).to_have_text("Videos of Task buttons")
    page.get_by_test_id("next-double").click()
    expect(page.locator("#toast")).to_contain_text("No double-annotation task for you now")
    page.get_by_test_id("next-objects").click()
    expect(page.locator("#annotate-view")).to_have_attribute("data-ready", str(video["id"]))
    title = page.get_by_test_id("task-title")
    expect(title).to_contain_text("· objects")
    task_id = int((title.text_content() or "").split()[1])
    assert api(live, "annotator", "GET", f"/api/tasks/{task_id}")["state"] == "claimed"

    boxes = {str(t): [10, 10, 60, 60] for t in (0, 30, 59)}  # every 30 frames and the last
    body = {"label": "ball", "boxes": boxes}
    api(live, "annotator", "POST", f"/api/videos/{video['id']}/objects", json=body)
    page.get_by_test_id("task-complete").click()
    expect(page.locator("#toast")).to_contain_text(f"Task {task_id} done: objects complete")
    expect(page.get_by_test_id("task-bar")).to_be_hidden()
    assert api(live, "annotator", "GET", f"/api/tasks/{task_id}")["state"] == "done"


def test_lead_marks_a_video_for_double_annotation_and_unmarks_it(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    body = {"keyframes": LINE, "interpolation": "linear"}
    api(live, "annotator", "POST", f"/api/videos/{video['id']}/tracks", json=body)
    sign_in(page, live, "lead")
    row = page.locator("#video-list li", has=page.get_by_test_id("mark-double")).last
    row.get_by_test_id("mark-double").click()  # the newest video: this test's
    expect(page.locator("#toast")).to_contain_text("a double-annotation task with 1 query points")
    tasks = api(live, "lead", "GET", f"/api/projects/{live.project_id}/tasks")
    assert [t["video_id"] for t in tasks if t["kind"] == "double"] == [video["id"]]
    page.get_by_test_id("dashboard-link").click()
    expect(page.get_by_test_id("agreement")).to_contain_text("waiting")

    # Unmarking it again, from the agreement table (nobody worked on it: one question).
    page.once("dialog", lambda dialog: dialog.accept())
    page.get_by_test_id("agreement").get_by_test_id("unmark-double").click()
    expect(page.locator("#toast")).to_contain_text("no longer marked for double annotation")
    expect(page.get_by_test_id("agreement")).to_have_count(0)
    tasks = api(live, "lead", "GET", f"/api/projects/{live.project_id}/tasks")
    assert [t for t in tasks if t["kind"] == "double"] == []
