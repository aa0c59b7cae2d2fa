"""Model suggestions in the annotation view (issues 7 and 13, item 5): pre-label, then accept
one (a job the client polls)."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Page, expect

from tests.browser.conftest import screenshot
from tests.browser.helpers import open_video, sign_in, tracks
from tests.live import LiveServer


def test_prelabel_and_accept_a_suggestion_as_a_track(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    with live.client("annotator") as client:
        response = client.post(
            f"/api/videos/{video['id']}/objects",
            json={"label": "ball", "boxes": {"0": [40, 40, 120, 120], "30": [60, 60, 140, 140]}},
        )
        assert response.status_code == 201, response.text
    sign_in(page, live)
    open_video(page, video)
    panel = page.get_by_test_id("suggestions")
    expect(panel).to_contain_text("Suggestions (0)")
    page.get_by_test_id("prelabel").click()
    # The project's M = 3 points in the object's boxes; the job runs the shipped model.
    expect(page.get_by_test_id("suggestion")).to_have_count(3, timeout=120_000)
    expect(panel).to_contain_text("tapnet:tapnet_small")
    assert tracks(live, video["id"]) == []  # suggestions are not tracks
    page.get_by_test_id("accept-suggestion").first.click()  # a job, polled
    expect(page.get_by_test_id("suggestion")).to_have_count(2, timeout=120_000)
    [track] = tracks(live, video["id"])
    expect(panel).to_contain_text(f"is now track {track['id']}")
    assert track["provenance"]["model"] == "two-stage:tapnet:tapnet_small"
    expect(page.locator(".doc-list li.selected")).to_have_count(1)
    screenshot(page, "suggestions-1400x860")
