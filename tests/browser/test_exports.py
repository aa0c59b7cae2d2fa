"""The lead's exports and dataset statistics on the dashboard, in Chromium: queue an export,
watch it finish, download the file (a real TAP-Vid pickle) and delete it; the statistics of
accepted and of all tracks, with their histograms; a dataset imported from a file, and one
of the wrong format refused."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from playwright.sync_api import Page, expect

from model.tapvid import read_dataset
from tests.browser.conftest import PageErrors, screenshot
from tests.browser.helpers import sign_in
from tests.browser.test_review import api
from tests.browser.test_workflow_client import LINE
from tests.live import LiveServer


def test_lead_exports_downloads_and_deletes_from_the_dashboard(
    page: Page, live: LiveServer, clip: Path, tmp_path: Path
) -> None:
    project = live.create_project("Exports")
    upload = live.upload(clip, project_id=project["id"])
    assert upload.status_code in (201, 202), upload.text
    video = live.wait_video(upload.json()["id"])
    body = {"keyframes": LINE, "interpolation": "linear"}
    track = api(live, "annotator", "POST", f"/api/videos/{video['id']}/tracks", json=body)

    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{project['id']}/dashboard")
    listing = page.get_by_test_id("export-list")
    expect(listing).to_contain_text("No exports yet.")
    page.get_by_test_id("export-resolution").select_option("native")
    page.get_by_test_id("export-tracks").select_option("all")
    page.get_by_test_id("export-start").click()
    row = page.get_by_test_id("export-row")
    expect(row).to_have_attribute("data-status", "done", timeout=30_000)
    expect(row).to_contain_text("tapvid-davis")
    expect(row).to_contain_text("1 video, 1 track")
    page.get_by_test_id("exports").scroll_into_view_if_needed()
    screenshot(page, "dashboard-exports")

    with page.expect_download() as download:
        row.get_by_test_id("export-download").click()
    path = tmp_path / download.value.suggested_filename
    download.value.save_as(path)
    assert path.name == f"project-{project['id']}-tapvid-davis-native.pkl"
    [(name, frames, points, occluded)] = read_dataset(path, "tapvid-davis")
    assert name == video["name"] and frames.shape == (60, video["height"], video["width"], 3)
    visible = ~np.array(track["occluded"])
    assert np.array_equal(occluded[0], ~visible)
    expected = np.array([p for p in track["points"] if p is not None]) / (
        video["width"],
        video["height"],
    )
    np.testing.assert_allclose(points[0][visible], expected, atol=1e-6)

    page.once("dialog", lambda dialog: dialog.accept())
    row.get_by_test_id("export-delete").click()
    expect(listing).to_contain_text("No exports yet.")
    assert api(live, "lead", "GET", f"/api/projects/{project['id']}/exports") == []


def test_lead_sees_the_dataset_statistics(page: Page, live: LiveServer, clip: Path) -> None:
    project = live.create_project("Statistics")
    upload = live.upload(clip, project_id=project["id"])
    video = live.wait_video(upload.json()["id"])
    body = {"keyframes": LINE, "interpolation": "linear"}
    api(live, "annotator", "POST", f"/api/videos/{video['id']}/tracks", json=body)

    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{project['id']}/dashboard")
    page.get_by_test_id("stats-accepted").click()
    stats = page.get_by_test_id("stats")
    expect(stats).to_contain_text("accepted tracks: 0 videos, 0 points, 1 video left out")
    expect(page.get_by_test_id("stats-plot")).to_have_count(0)
    page.get_by_test_id("stats-all").click()
    expect(stats).to_contain_text("all tracks: 1 video, 1 point")
    table = page.get_by_test_id("stats-table")
    expect(table.locator("tr", has_text="visible segments per track")).to_contain_text("1.00")
    plot = page.get_by_test_id("stats-plot")
    expect(plot).to_be_visible()
    assert plot.evaluate("img => img.complete && img.naturalWidth") > 100
    plot.scroll_into_view_if_needed()
    screenshot(page, "dashboard-stats")


def test_lead_imports_a_dataset_from_the_dashboard(
    page: Page, live: LiveServer, clip: Path, tmp_path: Path, errors: PageErrors
) -> None:
    source = live.create_project("Import source")
    upload = live.upload(clip, project_id=source["id"])
    video = live.wait_video(upload.json()["id"])
    body = {"keyframes": LINE, "interpolation": "linear"}
    api(live, "annotator", "POST", f"/api/videos/{video['id']}/tracks", json=body)
    with live.client("lead") as client:
        body = {"format": "tapvid-davis", "tracks": "all"}
        made = client.post(f"/api/projects/{source['id']}/exports", json=body).json()
        while client.get(f"/api/exports/{made['id']}").json()["status"] != "done":
            time.sleep(0.1)
        pickle = tmp_path / "birds.pkl"
        pickle.write_bytes(client.get(f"/api/exports/{made['id']}/download").content)
    target = live.create_project("Import target")

    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{target['id']}/dashboard")
    page.get_by_test_id("import-state").select_option("draft")
    page.get_by_test_id("import-file").set_input_files(str(pickle))
    page.get_by_test_id("import-start").click()
    status = page.get_by_test_id("import")
    expect(status).to_have_attribute("data-status", "done", timeout=30_000)
    expect(status).to_contain_text("birds.pkl: 1 video, 1 track imported")
    [imported] = api(live, "lead", "GET", f"/api/projects/{target['id']}/videos")
    assert (imported["name"], imported["n_frames"]) == (video["name"], 60)
    [track] = api(live, "lead", "GET", f"/api/videos/{imported['id']}/tracks")
    assert (track["state"], track["interpolation"]) == ("draft", "imported")

    errors.allow_http(422)
    page.get_by_test_id("import-format").select_option("tapvid-kinetics")  # the wrong format
    page.get_by_test_id("import-file").set_input_files(str(pickle))
    page.get_by_test_id("import-start").click()
    expect(status).to_have_attribute("data-status", "failed", timeout=30_000)
    expect(status).to_contain_text("birds.pkl:")
    assert len(api(live, "lead", "GET", f"/api/projects/{target['id']}/videos")) == 1
