"""Steps the browser tests share: sign in, open a video, click at a fraction of the frame."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Page, expect

from tests.live import LiveServer


def sign_in(page: Page, live: LiveServer, user: str = "annotator") -> None:
    page.goto(live.base_url + "/")
    page.get_by_test_id("login-username").fill(user)
    page.get_by_test_id("login-password").fill(f"{user}-password")
    page.get_by_test_id("login-submit").click()
    expect(page.locator("#video-heading")).to_contain_text("Videos of")  # a project is shown


def open_video(page: Page, video: dict[str, Any]) -> None:
    page.get_by_test_id("video-link").filter(has_text=video["name"]).last.click()
    expect(page.locator("#annotate-view")).to_have_attribute("data-ready", str(video["id"]))
    expect(page.locator("#frame-last-index")).to_have_text(str(video["n_frames"] - 1))
    expect(page.get_by_test_id("frame-index")).to_have_text("0")
    expect(page.get_by_test_id("frame-canvas")).to_be_visible()


def canvas_point(page: Page, fx: float, fy: float) -> tuple[float, float]:
    box = page.get_by_test_id("frame-canvas").bounding_box()
    assert box is not None
    return box["x"] + fx * box["width"], box["y"] + fy * box["height"]


def click_at(page: Page, fx: float, fy: float) -> None:
    """Click at a fraction of the canvas box (the same fraction of the image at fit)."""
    page.mouse.click(*canvas_point(page, fx, fy))


def go_to(page: Page, t: int) -> None:
    """Step with the buttons to frame t."""
    current = int(page.get_by_test_id("frame-index").text_content() or 0)
    button = "frame-next" if t > current else "frame-prev"
    for _ in range(abs(t - current)):
        page.get_by_test_id(button).click()
    expect(page.get_by_test_id("frame-index")).to_have_text(str(t))


def wait_saved(page: Page) -> None:
    # Generous: a save recomputes the dense track, which on a loaded 2-core machine has taken
    # more than 5 s (a wait, not a timing assertion; the autosave itself fires within 0.35 s).
    expect(page.get_by_test_id("save-state")).to_contain_text("saved", timeout=30_000)
    expect(page.get_by_test_id("save-state")).to_have_attribute("data-state", "saved")


def tracks(live: LiveServer, video_id: int, role: str = "annotator") -> list[dict[str, Any]]:
    with live.client(role) as client:
        response = client.get(f"/api/videos/{video_id}/tracks")
        assert response.status_code == 200, response.text
        return response.json()
