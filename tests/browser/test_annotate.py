"""The point-annotation flow in real Chromium against the real server (issue 4)."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Browser, Page, expect

from tests.browser.conftest import HEIGHT, WIDTH, PageErrors, open_page, screenshot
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


def near(kf: dict[str, Any], x: float, y: float) -> bool:
    return abs(kf["x"] - x) <= 0.5 and abs(kf["y"] - y) <= 0.5


def test_track_enter_move_exit_reenter_delete_and_reload(
    page: Page, live: LiveServer, video: dict[str, Any], browser: Browser, errors: PageErrors
) -> None:
    sign_in(page, live)
    open_video(page, video)
    page.get_by_test_id("track-new").click()
    click_at(page, 0.25, 0.5)  # ENTER at t=0
    go_to(page, 20)
    click_at(page, 0.5, 0.25)  # MOVE at t=20
    go_to(page, 30)
    click_at(page, 0.625, 0.375)  # MOVE at t=30
    page.get_by_test_id("track-exit").click()  # ... which becomes the EXIT
    go_to(page, 40)
    click_at(page, 0.75, 0.75)  # after an EXIT: a new ENTER
    go_to(page, 45)
    click_at(page, 0.8, 0.7)  # MOVE at t=45
    page.get_by_test_id("frame-next").click()
    page.get_by_test_id("frame-prev").click()
    page.keyboard.press("Delete")  # delete the MOVE at t=45
    wait_saved(page)

    [track] = tracks(live, video["id"])
    kinds = [(k["t"], k["kind"]) for k in track["keyframes"]]
    assert kinds == [(0, "ENTER"), (20, "MOVE"), (30, "EXIT"), (40, "ENTER")]
    expected = [(0.25, 0.5), (0.5, 0.25), (0.625, 0.375), (0.75, 0.75)]
    for kf, (fx, fy) in zip(track["keyframes"], expected, strict=True):
        assert near(kf, fx * WIDTH, fy * HEIGHT), (kf, fx * WIDTH, fy * HEIGHT)
    assert track["occluded"][35] and not track["occluded"][25] and not track["occluded"][50]
    screenshot(page, "annotate-1400x860")

    # Reload: still signed in, same track, same keyframes shown.
    page.reload()
    expect(page.get_by_test_id("frame-index")).to_have_text("0")
    expect(page.locator("#info .kf-list li")).to_have_count(4)
    expect(page.locator(".doc-list li.selected .meta")).to_contain_text("4 keyframes")
    assert tracks(live, video["id"])[0]["revision"] == track["revision"]

    # A smaller window, with the frame zoomed in.
    small = open_page(browser, errors, 1024, 640)
    sign_in(small, live)
    open_video(small, video)
    go_to(small, 20)
    small.keyboard.press("f")
    screenshot(small, "annotate-1024x640-zoomed")
    small.context.close()


def test_conflicting_edit_from_a_second_session_loses_nothing(
    page: Page, live: LiveServer, video: dict[str, Any], errors: PageErrors
) -> None:
    errors.allow_http(409)
    sign_in(page, live)
    open_video(page, video)
    page.get_by_test_id("track-new").click()
    click_at(page, 0.5, 0.5)
    wait_saved(page)
    [track] = tracks(live, video["id"])

    # A second session of the same annotator saves a new revision behind the page's back.
    token = live.login("annotator", "annotator-password").json()["token"]
    with live.client() as other:
        other.headers["Authorization"] = f"Bearer {token}"
        keyframes = [*track["keyframes"], {"t": 10, "x": 100.0, "y": 100.0, "kind": "MOVE"}]
        body = {"base_revision": track["revision"], "keyframes": keyframes, "tag": "from-other"}
        response = other.put(f"/api/tracks/{track['id']}", json=body)
        assert response.status_code == 200, response.text

    go_to(page, 25)
    click_at(page, 0.25, 0.75)
    save_state = page.get_by_test_id("save-state")
    expect(save_state).to_contain_text("conflict")
    wait_saved(page)
    expect(save_state).to_contain_text("conflict")  # says that one was resolved

    [stored] = tracks(live, video["id"])
    assert stored["tag"] == "from-other"
    assert [(k["t"], k["kind"]) for k in stored["keyframes"]] == [
        (0, "ENTER"),
        (10, "MOVE"),
        (25, "MOVE"),
    ]
    assert near(stored["keyframes"][2], 0.25 * WIDTH, 0.75 * HEIGHT)
    expect(page.locator(".doc-list li.selected input")).to_have_value("from-other")
    screenshot(page, "conflict-resolved")


def test_keyboard_shortcuts(page: Page, live: LiveServer, video: dict[str, Any]) -> None:
    sign_in(page, live)
    open_video(page, video)
    index = page.get_by_test_id("frame-index")
    page.keyboard.press("ArrowRight")
    expect(index).to_have_text("1")
    page.keyboard.press("Shift+ArrowRight")
    expect(index).to_have_text("11")
    page.keyboard.press("ArrowLeft")
    expect(index).to_have_text("10")
    page.locator("#step").fill("5")
    page.locator("#step").press("Enter")
    page.get_by_test_id("frame-canvas").hover()
    page.keyboard.press("Shift+ArrowLeft")
    expect(index).to_have_text("5")
    page.keyboard.press("End")
    expect(index).to_have_text(str(video["n_frames"] - 1))
    page.keyboard.press("Home")
    expect(index).to_have_text("0")

    page.keyboard.press("?")
    expect(page.locator("#help-overlay")).to_be_visible()
    expect(page.locator("#help-overlay")).to_contain_text("EXIT")
    screenshot(page, "help-overlay")
    page.keyboard.press("Escape")
    expect(page.locator("#help-overlay")).to_be_hidden()

    page.keyboard.press("n")
    click_at(page, 0.5, 0.5)
    page.keyboard.press("Shift+ArrowRight")  # the step of 5 was kept
    expect(index).to_have_text("5")
    page.keyboard.press("e")  # EXIT at t=5 at the held position
    page.keyboard.press("l")  # linear interpolation
    page.keyboard.press("[")
    expect(index).to_have_text("0")
    page.keyboard.press("]")
    expect(index).to_have_text("5")
    wait_saved(page)
    [track] = tracks(live, video["id"])
    assert [(k["t"], k["kind"]) for k in track["keyframes"]] == [(0, "ENTER"), (5, "EXIT")]
    assert track["interpolation"] == "linear"

    # Holding the step key: frames arrive from the prefetched neighbourhood.
    page.keyboard.press("Home")
    page.wait_for_timeout(300)
    started = page.evaluate("performance.now()")
    for _ in range(20):
        page.keyboard.press("ArrowRight")
    expect(index).to_have_text("20")
    elapsed = page.evaluate("performance.now()") - started
    print(f"20 steps in {elapsed:.0f} ms ({20000 / max(elapsed, 1):.0f} steps/s)")


def test_drag_a_keyframe(page: Page, live: LiveServer, video: dict[str, Any]) -> None:
    sign_in(page, live)
    open_video(page, video)
    page.get_by_test_id("track-new").click()
    click_at(page, 0.5, 0.5)
    wait_saved(page)
    page.mouse.move(*canvas_point(page, 0.5, 0.5))
    page.mouse.down()
    page.mouse.move(*canvas_point(page, 0.3, 0.6), steps=8)
    page.mouse.up()
    wait_saved(page)
    [track] = tracks(live, video["id"])
    assert [k["kind"] for k in track["keyframes"]] == ["ENTER"]
    assert near(track["keyframes"][0], 0.3 * WIDTH, 0.6 * HEIGHT), track["keyframes"]


def test_leaving_a_video_page_draws_nothing_it_closed(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    """The workspace closes its frames when the page is left; a redraw on its way then (the
    magnifier following the mouse, a resize) must not draw a closed bitmap (a console error,
    which fails the test through the page fixture)."""
    sign_in(page, live)
    for _ in range(3):
        open_video(page, video)
        page.keyboard.press("m")  # the magnifier redraws on every mouse move
        x, y = canvas_point(page, 0.5, 0.5)
        page.mouse.move(x, y)
        page.evaluate("location.hash = '#/projects'")
        page.mouse.move(x + 40, y - 20, steps=4)
        page.set_viewport_size({"width": 1100, "height": 700})
        page.set_viewport_size({"width": 1400, "height": 860})
        expect(page.locator("#video-heading")).to_contain_text("Videos of")
        page.keyboard.press("m")


def test_the_tools_stay_in_view_with_thirty_tracks(
    page: Page, live: LiveServer, video: dict[str, Any]
) -> None:
    for i in range(30):
        keyframes = [{"t": i % 10, "x": 10.0 + i, "y": 20.0, "kind": "ENTER"}]
        with live.client("annotator") as client:
            created = client.post(
                f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes}
            )
            assert created.status_code == 201, created.text
    sign_in(page, live)
    open_video(page, video)
    rows = page.locator("#doc-list li")
    expect(rows).to_have_count(30)
    rows.last.scroll_into_view_if_needed()
    height = page.viewport_size["height"]
    for tool in ("track-new", "track-exit", "track-submit", "track-remove", "undo", "redo"):
        box = page.get_by_test_id(tool).bounding_box()
        assert box is not None and 0 <= box["y"] and box["y"] + box["height"] <= height, tool
    assert rows.last.bounding_box()["y"] + rows.last.bounding_box()["height"] <= height
    screenshot(page, "annotate-thirty-tracks")
