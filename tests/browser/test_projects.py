"""A lead creates a project and adds videos from the browser, in Chromium: each upload has a
progress bar, the video then shows its ingest, and a file that is no video says why."""

from __future__ import annotations

from pathlib import Path

from playwright.sync_api import Page, expect

from tests.browser.conftest import PageErrors, screenshot
from tests.browser.helpers import sign_in
from tests.browser.test_review import api
from tests.live import LiveServer


def test_lead_creates_a_project_and_uploads_videos(
    page: Page, live: LiveServer, clip: Path, tmp_path: Path, errors: PageErrors
) -> None:
    sign_in(page, live, "lead")
    page.get_by_test_id("new-project-name").fill("Uploaded <b>birds</b>")
    page.get_by_test_id("new-project-create").click()
    heading = page.locator("#video-heading")
    expect(heading).to_have_text("Videos of Uploaded <b>birds</b>")  # text, never HTML
    [project] = [p for p in api(live, "lead", "GET", "/api/projects") if "birds" in p["name"]]
    expect(page.get_by_test_id("video-link")).to_have_count(0)

    notes = tmp_path / "notes.txt"
    notes.write_text("not a video")
    errors.allow_http(415)
    errors.allow_http(422)
    page.get_by_test_id("add-videos").set_input_files([str(clip), str(notes)])
    uploads = page.get_by_test_id("upload")
    expect(uploads).to_have_count(2)
    expect(uploads.nth(0)).to_have_attribute("data-status", "done", timeout=30_000)
    expect(uploads.nth(1)).to_have_attribute("data-status", "failed", timeout=30_000)
    expect(uploads.nth(1)).to_contain_text("notes.txt")
    link = page.locator("a[data-testid=video-link]", has_text="scene.mp4")
    expect(link).to_be_visible(timeout=60_000)  # a link once ingest is done
    screenshot(page, "projects-uploads")
    [video] = api(live, "lead", "GET", f"/api/projects/{project['id']}/videos")
    assert (video["name"], video["status"], video["n_frames"]) == ("scene.mp4", "ready", 60)

    for role in ("annotator", "reviewer"):
        page.locator("#logout").click()
        expect(page.get_by_test_id("login-username")).to_be_visible()
        sign_in(page, live, role)
        expect(page.get_by_test_id("new-project")).to_be_hidden()
        expect(page.get_by_test_id("add-videos")).to_be_hidden()


def test_lead_deletes_videos_and_is_asked_again_for_an_annotated_one(
    page: Page, live: LiveServer, clip: Path, errors: PageErrors
) -> None:
    project = live.create_project("Deleting")
    ids = []
    for _ in range(2):
        upload = live.upload(clip, project_id=project["id"])
        ids.append(live.wait_video(upload.json()["id"])["id"])
    keyframes = [{"t": 0, "x": 5, "y": 5, "kind": "ENTER"}]
    api(live, "annotator", "POST", f"/api/videos/{ids[1]}/tracks", json={"keyframes": keyframes})

    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{project['id']}")
    expect(page.locator("#video-heading")).to_have_text("Videos of Deleting")
    rows = page.locator("#video-list li", has=page.get_by_test_id("delete-video"))
    expect(rows).to_have_count(2)
    page.once("dialog", lambda dialog: dialog.accept())
    rows.first.get_by_test_id("delete-video").click()  # nobody annotated it: one question
    expect(page.locator("#toast")).to_contain_text("scene.mp4 is deleted")
    expect(rows).to_have_count(1)

    errors.allow_http(409)
    questions: list[str] = []

    def answer(dialog) -> None:  # noqa: ANN001
        questions.append(dialog.message)
        dialog.accept() if len(questions) == 1 else dialog.dismiss()

    page.on("dialog", answer)
    rows.first.get_by_test_id("delete-video").click()  # annotated: asked again, and declined
    expect(page.locator("#toast")).to_contain_text("1 tracks and 0 objects")
    assert len(questions) == 2 and "Delete it anyway?" in questions[1]
    expect(rows).to_have_count(1)
    videos = api(live, "lead", "GET", f"/api/projects/{project['id']}/videos")
    assert [v["id"] for v in videos] == [ids[1]]


def test_the_save_pill_shows_only_once_signed_in(page: Page, live: LiveServer) -> None:
    page.goto(live.base_url + "/")
    expect(page.get_by_test_id("login-username")).to_be_visible()
    expect(page.get_by_test_id("save-state")).to_be_hidden()
    sign_in(page, live)
    expect(page.get_by_test_id("save-state")).to_be_visible()
