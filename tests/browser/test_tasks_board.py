"""The lead's task board on the dashboard, in Chromium: a ready video's objects task, given
to an annotator and back to the queue."""

from __future__ import annotations

from pathlib import Path

from playwright.sync_api import Page, expect

from tests.browser.helpers import sign_in
from tests.browser.test_review import api
from tests.live import LiveServer


def test_lead_gives_a_task_to_an_annotator_and_back_to_the_queue(
    page: Page, live: LiveServer, clip: Path
) -> None:
    project = live.create_project("Task board")
    upload = live.upload(clip, project_id=project["id"])
    assert live.wait_video(upload.json()["id"])["status"] == "ready"
    [task] = api(live, "lead", "GET", f"/api/projects/{project['id']}/tasks")
    assert (task["kind"], task["state"]) == ("objects", "open")

    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{project['id']}/dashboard")
    row = page.locator(f"[data-testid=task-row][data-task='{task['id']}']")
    expect(row).to_have_attribute("data-state", "open")
    expect(row).to_contain_text("scene.mp4")
    row.get_by_test_id("task-assign").select_option(label="annotator (annotator)")
    expect(page.locator("#toast")).to_contain_text(f"Task {task['id']} given to annotator")
    expect(row).to_have_attribute("data-state", "claimed")
    expect(row).to_contain_text("annotator")
    held = api(live, "lead", "GET", f"/api/tasks/{task['id']}")
    assert (held["state"], held["assignee"]) == ("claimed", "annotator")

    row.get_by_test_id("task-assign").select_option(label="(queue)")
    expect(page.locator("#toast")).to_contain_text(f"Task {task['id']} is back in the queue")
    expect(row).to_have_attribute("data-state", "open")
    assert api(live, "lead", "GET", f"/api/tasks/{task['id']}")["assignee"] is None
