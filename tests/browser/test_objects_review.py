"""Stage 1 objects, the read-only review view, and signing in and out (issue 4)."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Page, expect

from tests.browser.conftest import HEIGHT, WIDTH, PageErrors, screenshot
from tests.browser.helpers import (
    canvas_point,
    click_at,
    go_to,
    open_video,
    sign_in,
    tracks,
    wait_saved,
)
from tests.live import LiveServer


def drag(page: Page, a: tuple[float, float], b: tuple[float, float]) -> None:
    page.mouse.move(*canvas_point(page, *a))
    page.mouse.down()
    page.mouse.move(*canvas_point(page, *b), steps=6)
    page.mouse.up()


def new_object(page: Page, label: str) -> None:
    """Stage 1, and a NEW object with ``label`` (selected)."""
    page.keyboard.press("1")
    page.locator("#object-label").fill(label)
    page.locator("#object-new").click()
    expect(page.locator(".doc-list li.selected input")).to_have_value(label)


def objects(live: LiveServer, video_id: int) -> list[dict[str, Any]]:
    with live.client("annotator") as client:
        return client.get(f"/api/videos/{video_id}/objects").json()


def test_objects_boxes_every_interval_then_a_track_on_the_object(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    sign_in(page, live)
    open_video(page, video)
    new_object(page, "cup")
    drag(page, (0.1, 0.2), (0.4, 0.6))
    page.locator("#object-next-due").click()
    expect(page.get_by_test_id("frame-index")).to_have_text("30")
    drag(page, (0.5, 0.25), (0.8, 0.75))
    wait_saved(page)
    [obj] = objects(live, video["id"])
    assert obj["label"] == "cup"
    assert set(obj["boxes"]) == {"0", "30"}
    expected = (0.1 * WIDTH, 0.2 * HEIGHT, 0.4 * WIDTH, 0.6 * HEIGHT)
    for got, want in zip(obj["boxes"]["0"], expected, strict=True):
        assert abs(got - want) <= 0.5, (obj["boxes"]["0"], expected)
    go_to(page, 15)
    screenshot(page, "objects-interpolated-box")

    page.keyboard.press("2")
    page.get_by_test_id("track-new").click()
    click_at(page, 0.5, 0.5)
    wait_saved(page)
    [track] = tracks(live, video["id"])
    assert track["object_id"] == obj["id"]
    assert track["tag"].startswith("cup")


def test_review_view_overlays_the_last_round_s_result_read_only(
    page: Page, live: LiveServer, video: dict[str, Any], errors: PageErrors
) -> None:
    """The overlay is the track as the round found it, by someone else: nothing in the first
    round (never the annotator's own previous autosave), the annotator's submission when
    the next reviewer looks at a correction."""
    first = [
        {"t": 0, "x": 40.0, "y": 40.0, "kind": "ENTER"},
        {"t": 30, "x": 200.0, "y": 60.0, "kind": "EXIT"},
    ]
    with live.client("annotator") as client:
        track = client.post(
            f"/api/videos/{video['id']}/tracks", json={"keyframes": first, "tag": "hand"}
        ).json()
        second = [first[0], {"t": 15, "x": 150.0, "y": 160.0, "kind": "MOVE"}, first[1]]
        body = {"base_revision": 1, "keyframes": second}
        assert client.put(f"/api/tracks/{track['id']}", json=body).status_code == 200
        assert client.post(f"/api/tracks/{track['id']}/submit").status_code == 200
    sign_in(page, live, "reviewer")
    page.goto(f"{live.base_url}/#/videos/{video['id']}/review/{track['id']}")
    expect(page.locator("#annotate-view")).to_have_attribute("data-ready", str(video["id"]))
    bar = page.locator("#review-bar")
    expect(bar).to_contain_text(f"Review of track {track['id']} r2")
    expect(bar).to_contain_text("first round: nothing earlier to compare")
    go_to(page, 15)
    click_at(page, 0.9, 0.9)  # read-only: nothing changes
    page.keyboard.press("e")
    expect(page.get_by_test_id("track-new")).to_be_disabled()
    assert tracks(live, video["id"])[0]["revision"] == 2

    with live.client("reviewer") as client:  # round 1: the reviewer corrects the MOVE
        task = client.get("/api/tasks/next", params={"kind": "review"}).json()
        assert task["track_id"] == track["id"]
        corrected = [first[0], {"t": 15, "x": 120.0, "y": 150.0, "kind": "MOVE"}, first[1]]
        verdict = {"verdict": "correct", "base_revision": 2, "keyframes": corrected}
        answer = client.post(f"/api/tracks/{track['id']}/review", json=verdict)
        assert answer.status_code == 200, answer.text
    errors.allow_http(401)  # requests under way when the token is revoked
    page.locator("#logout").click()
    sign_in(page, live, "lead")  # round 2 goes to someone else: the overlay is round 1's start
    page.goto(f"{live.base_url}/#/videos/{video['id']}/review/{track['id']}")
    expect(bar).to_contain_text(f"Review of track {track['id']} r3")
    expect(bar).to_contain_text("round 1's result r2 by annotator overlaid")
    screenshot(page, "review")
    page.locator("#review-bar a").click()
    expect(bar).to_be_hidden()
    with live.client("lead") as client:  # close round 2: no review task left for other tests
        task = client.get("/api/tasks/next", params={"kind": "review"}).json()
        agree = {"verdict": "agree", "base_revision": 3}
        assert client.post(f"/api/tracks/{task['track_id']}/review", json=agree).status_code == 200


def test_sign_in_errors_and_sign_out(page: Page, live: LiveServer, errors: Any) -> None:
    errors.allow_http(401)
    page.goto(live.base_url + "/")
    page.get_by_test_id("login-username").fill("annotator")
    page.get_by_test_id("login-password").fill("wrong")
    page.get_by_test_id("login-submit").click()
    expect(page.locator("#login-error")).to_contain_text("wrong user name or password")
    sign_in(page, live)
    expect(page.locator(".videos .bar").first).to_contain_text("frames ready")
    screenshot(page, "projects")
    errors.allow_http(401)  # requests under way when the token is revoked
    page.locator("#logout").click()
    expect(page.get_by_test_id("login-username")).to_be_visible()
    page.reload()
    expect(page.get_by_test_id("login-username")).to_be_visible()
