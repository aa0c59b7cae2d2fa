"""Deleting tracks and objects, undo and redo, and dragging a keyframe along the timeline, in
real Chromium against the real server; every outcome is checked through the API after the
autosave (issue 16)."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Page, expect

from tests.browser.conftest import HEIGHT, WIDTH, screenshot
from tests.browser.helpers import canvas_point, click_at, open_video, sign_in, tracks, wait_saved
from tests.browser.test_objects_review import drag, new_object, objects
from tests.live import LiveServer


def near(kf: dict[str, Any], x: float, y: float) -> bool:
    return abs(kf["x"] - x) <= 0.5 and abs(kf["y"] - y) <= 0.5


def _track_then(live: LiveServer, video: dict, action: str) -> int:
    """A one-keyframe track made through the API, then submitted or deleted; its id."""
    keyframes = [{"t": 0, "x": 30.0, "y": 30.0, "kind": "ENTER"}]
    with live.client("annotator") as client:
        made = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes})
        tid = made.json()["id"]
        done = client.post(f"/api/tracks/{tid}/submit") if action == "submit" else None
        done = done or client.delete(f"/api/tracks/{tid}")
        assert done.status_code in (200, 204), done.text
    return tid


def _one_keyframe(live: LiveServer, video_id: int) -> dict[str, Any]:
    [track] = tracks(live, video_id)
    [keyframe] = track["keyframes"]
    return {**keyframe, "revision": track["revision"], "id": track["id"]}


def test_undo_and_redo_a_keyframe_move(page: Page, live: LiveServer, video: dict) -> None:
    sign_in(page, live)
    open_video(page, video)
    page.get_by_test_id("track-new").click()
    click_at(page, 0.5, 0.5)
    wait_saved(page)
    expect(page.get_by_test_id("undo")).to_be_enabled()
    drag(page, (0.5, 0.5), (0.3, 0.6))  # the keyframe, dragged on the frame
    wait_saved(page)
    moved = _one_keyframe(live, video["id"])
    assert near(moved, 0.3 * WIDTH, 0.6 * HEIGHT), moved

    page.keyboard.press("Control+z")
    wait_saved(page)
    undone = _one_keyframe(live, video["id"])
    assert near(undone, 0.5 * WIDTH, 0.5 * HEIGHT), undone
    assert undone["revision"] == moved["revision"] + 1  # an undo is a new revision
    expect(page.locator("#toast")).to_contain_text("Undone: keyframe")

    page.get_by_test_id("redo").click()
    wait_saved(page)
    redone = _one_keyframe(live, video["id"])
    assert near(redone, 0.3 * WIDTH, 0.6 * HEIGHT) and redone["revision"] == undone["revision"] + 1
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+y")  # the other redo key
    wait_saved(page)
    assert near(_one_keyframe(live, video["id"]), 0.3 * WIDTH, 0.6 * HEIGHT)
    with live.client("annotator") as client:
        history = client.get(f"/api/tracks/{redone['id']}/revisions").json()
    assert len(history) >= 5  # click, drag, undo, redo, undo, redo: every step kept


def test_delete_a_track_then_undo_and_redo_the_delete(
    page: Page, live: LiveServer, video: dict
) -> None:
    sign_in(page, live)
    open_video(page, video)
    page.get_by_test_id("track-new").click()
    click_at(page, 0.4, 0.4)
    wait_saved(page)
    [track] = tracks(live, video["id"])
    page.get_by_test_id("track-remove").click()
    expect(page.locator("#doc-list li")).to_have_text("No tracks: press NEW.")
    assert tracks(live, video["id"]) == []

    page.keyboard.press("Control+z")
    expect(page.locator("#doc-list li")).to_have_count(1)
    [back] = tracks(live, video["id"])
    assert (back["id"], back["keyframes"]) == (track["id"], track["keyframes"])
    click_at(page, 0.6, 0.6)  # the restored track is editable again
    wait_saved(page)
    assert near(_one_keyframe(live, video["id"]), 0.6 * WIDTH, 0.6 * HEIGHT)

    page.keyboard.press("Control+Shift+Z")  # redo of the edit: nothing to redo after it
    page.keyboard.press("Shift+Delete")
    expect(page.locator("#doc-list li")).to_have_text("No tracks: press NEW.")
    assert tracks(live, video["id"]) == []
    page.get_by_test_id("undo").click()
    expect(page.locator("#doc-list li")).to_have_count(1)
    page.get_by_test_id("redo").click()
    expect(page.locator("#doc-list li")).to_have_text("No tracks: press NEW.")
    assert tracks(live, video["id"]) == []
    with live.client("lead") as client:
        deleted = client.get(f"/api/videos/{video['id']}/tracks", params={"deleted": True})
    assert [t["id"] for t in deleted.json()] == [track["id"]]


def test_a_reviewed_track_asks_before_it_is_deleted(
    page: Page, live: LiveServer, video: dict
) -> None:
    _track_then(live, video, "submit")
    sign_in(page, live, "lead")
    open_video(page, video)
    questions: list[str] = []

    def answer(dialog: Any) -> None:
        questions.append(dialog.message)
        dialog.dismiss() if len(questions) == 1 else dialog.accept()

    page.on("dialog", answer)
    page.get_by_test_id("track-remove").click()  # dismissed: nothing happens
    expect(page.locator("#doc-list li")).to_have_count(1)
    assert len(tracks(live, video["id"])) == 1
    page.get_by_test_id("track-remove").click()
    # The lead's list then shows the track among the deleted ones, to restore it: the rows
    # the list had an instant before (only "No tracks") are not a state to wait for.
    expect(page.get_by_test_id("deleted-row")).to_have_count(1)
    expect(page.locator("#doc-list li").first).to_have_text("No tracks: press NEW.")
    assert tracks(live, video["id"]) == [] and "reviewed" in questions[0]


def test_undo_and_redo_a_box_edit_and_an_object_delete(
    page: Page, live: LiveServer, video: dict
) -> None:
    sign_in(page, live)
    open_video(page, video)
    new_object(page, "cup")
    drag(page, (0.1, 0.2), (0.4, 0.6))
    wait_saved(page)
    drag(page, (0.5, 0.5), (0.9, 0.9))  # the box on frame 0 drawn again
    wait_saved(page)
    [obj] = objects(live, video["id"])
    assert obj["boxes"]["0"][0] == 0.5 * WIDTH

    page.keyboard.press("Control+z")
    wait_saved(page)
    [obj] = objects(live, video["id"])
    assert obj["boxes"]["0"] == [0.1 * WIDTH, 0.2 * HEIGHT, 0.4 * WIDTH, 0.6 * HEIGHT]
    page.keyboard.press("Control+y")
    wait_saved(page)
    [obj] = objects(live, video["id"])
    assert obj["boxes"]["0"] == [0.5 * WIDTH, 0.5 * HEIGHT, 0.9 * WIDTH, 0.9 * HEIGHT]

    page.keyboard.press("2")  # a track on the object, then the object deleted with it
    page.get_by_test_id("track-new").click()
    click_at(page, 0.7, 0.7)
    wait_saved(page)
    [track] = tracks(live, video["id"])
    assert track["object_id"] == obj["id"]
    page.keyboard.press("1")
    page.once("dialog", lambda dialog: dialog.accept())  # "Delete cup and its 1 track(s)?"
    page.get_by_test_id("object-remove").click()
    expect(page.locator("#doc-list li")).to_have_text("No objects: NEW object.")
    assert objects(live, video["id"]) == [] and tracks(live, video["id"]) == []
    page.keyboard.press("Control+z")
    expect(page.locator("#doc-list li")).to_have_count(1)
    assert [o["id"] for o in objects(live, video["id"])] == [obj["id"]]
    assert [t["id"] for t in tracks(live, video["id"])] == [track["id"]]
    page.keyboard.press("2")
    expect(page.locator("#doc-list li")).to_have_count(1)


def test_a_keyframe_dragged_on_the_timeline_moves_to_that_frame(
    page: Page, live: LiveServer, video: dict
) -> None:
    keyframes = [
        {"t": 0, "x": 30.0, "y": 30.0, "kind": "ENTER"},
        {"t": 10, "x": 60.0, "y": 40.0, "kind": "MOVE"},
        {"t": 30, "x": 90.0, "y": 50.0, "kind": "EXIT"},
    ]
    with live.client("annotator") as client:
        made = client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes})
        assert made.status_code == 201, made.text
    sign_in(page, live)
    open_video(page, video)
    # Measured in one step in the page: the timeline is drawn anew on every render (the
    # track's hints arriving, say), and a strip found and then measured may be gone by then.
    strip = page.evaluate(
        "() => { const r = document.querySelector('[data-testid=timeline-strip]')"
        ".getBoundingClientRect(); return { x: r.x, y: r.y, width: r.width, height: r.height }; }"
    )
    assert strip["width"] > 0 and strip["height"] > 0
    n = video["n_frames"]

    def at(t: float) -> tuple[float, float]:
        return strip["x"] + (t / n) * strip["width"] + 1, strip["y"] + strip["height"] / 2

    page.mouse.move(*at(10))
    page.mouse.down()
    page.mouse.move(*at(20.2), steps=6)
    screenshot(page, "timeline-keyframe-drag")
    page.mouse.up()
    expect(page.get_by_test_id("frame-index")).to_have_text("20")
    wait_saved(page)
    [track] = tracks(live, video["id"])
    assert [(k["t"], k["kind"]) for k in track["keyframes"]] == [
        (0, "ENTER"),
        (20, "MOVE"),
        (30, "EXIT"),
    ]
    assert (track["keyframes"][1]["x"], track["keyframes"][1]["y"]) == (60.0, 40.0)
    page.mouse.move(*at(20))  # past its neighbour: refused, nothing changes
    page.mouse.down()
    page.mouse.move(*at(40.2), steps=6)
    page.mouse.up()
    expect(page.locator("#toast")).to_contain_text("between its neighbouring keyframes")
    assert [k["t"] for k in tracks(live, video["id"])[0]["keyframes"]] == [0, 20, 30]
    page.mouse.click(*at(0))  # a click on a keyframe seeks to it
    expect(page.get_by_test_id("frame-index")).to_have_text("0")
    assert canvas_point(page, 0.5, 0.5)  # the frame is still shown


def test_a_lead_restores_a_deleted_track_from_the_list(
    page: Page, live: LiveServer, video: dict
) -> None:
    tid = _track_then(live, video, "delete")
    sign_in(page, live, "lead")
    open_video(page, video)
    row = page.get_by_test_id("deleted-row")
    expect(row).to_contain_text(f"#{tid}")
    row.get_by_test_id("restore").click()
    expect(page.get_by_test_id("deleted-row")).to_have_count(0)
    expect(page.get_by_test_id("track-row")).to_have_count(1)
    assert [t["id"] for t in tracks(live, video["id"])] == [tid]
