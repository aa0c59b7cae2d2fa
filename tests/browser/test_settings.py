"""The lead's project settings and team on the dashboard, in Chromium: change the workflow
numbers and the review order, add a user who can then sign in, a refused user name, and
deactivate, reactivate, change the role and the password of a user; the only lead stays."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser.conftest import PageErrors, screenshot
from tests.browser.helpers import sign_in
from tests.browser.test_review import api
from tests.live import LiveServer


def test_lead_changes_settings_and_adds_a_user(
    page: Page, live: LiveServer, errors: PageErrors
) -> None:
    project = live.create_project("Settings")
    sign_in(page, live, "lead")
    page.goto(f"{live.base_url}/#/projects/{project['id']}/dashboard")
    rounds = page.get_by_test_id("setting-min_review_rounds")
    expect(rounds).to_have_value("1")
    expect(page.get_by_test_id("setting-review_order")).to_have_value("submitted")
    rounds.fill("2")
    page.get_by_test_id("setting-review_order").select_option("model_score")
    page.get_by_test_id("setting-description").fill("Birds <i>in flight</i>")
    page.get_by_test_id("setting-name").fill("Settings (renamed)")
    page.get_by_test_id("settings-save").click()
    expect(page.locator("#toast")).to_contain_text(
        "Settings saved: min_review_rounds, review_order, description, name"
    )
    expect(page.locator("#dashboard-heading")).to_have_text("Dashboard of Settings (renamed)")
    stored = api(live, "lead", "GET", f"/api/projects/{project['id']}")
    assert (stored["min_review_rounds"], stored["review_order"]) == (2, "model_score")
    assert stored["description"] == "Birds <i>in flight</i>" and stored["box_interval"] == 30
    assert stored["name"] == "Settings (renamed)"

    # Below the minimum: the form refuses it, so nothing is sent (the server would refuse it
    # too, so the stored value alone could not tell).
    patches: list[str] = []
    page.on("request", lambda r: patches.append(r.url) if r.method == "PATCH" else None)
    page.get_by_test_id("setting-lease_minutes").fill("0")
    page.get_by_test_id("settings-save").click()
    assert page.get_by_test_id("setting-lease_minutes").evaluate("e => e.validity.valid") is False
    assert patches == []
    assert api(live, "lead", "GET", f"/api/projects/{project['id']}")["lease_minutes"] == 30
    page.reload()
    expect(page.get_by_test_id("setting-min_review_rounds")).to_have_value("2")
    expect(page.get_by_test_id("setting-lease_minutes")).to_have_value("30")

    page.get_by_test_id("add-user-name").fill("carol")
    page.get_by_test_id("add-user-role").select_option("reviewer")
    page.get_by_test_id("add-user-password").fill("carol-password")
    page.get_by_test_id("add-user-submit").click()
    expect(page.locator("#toast")).to_contain_text("User carol added as reviewer")
    expect(page.locator("[data-testid=user-row][data-user=carol] select")).to_have_value("reviewer")
    expect(page.get_by_test_id("add-user-name")).to_have_value("")

    errors.allow_http(409)
    page.get_by_test_id("add-user-name").fill("carol")
    page.get_by_test_id("add-user-password").fill("another-password")
    page.get_by_test_id("add-user-submit").click()
    expect(page.locator("#toast")).to_contain_text("carol")
    page.get_by_test_id("project-settings").scroll_into_view_if_needed()
    screenshot(page, "dashboard-settings")
    assert [
        u["role"] for u in api(live, "lead", "GET", "/api/users") if u["username"] == "carol"
    ] == ["reviewer"]
    assert live.login("carol", "carol-password").status_code == 200

    carol = page.locator("[data-testid=user-row][data-user=carol]")
    carol.get_by_test_id("user-active").uncheck()
    expect(page.locator("#toast")).to_contain_text("carol is reviewer, inactive (signed out)")
    expect(carol).to_have_attribute("data-active", "false")
    assert live.login("carol", "carol-password").status_code == 401
    carol.get_by_test_id("user-active").check()
    expect(carol).to_have_attribute("data-active", "true")
    carol.get_by_test_id("user-role").select_option("annotator")
    expect(page.locator("#toast")).to_contain_text("carol is annotator, active")
    page.once("dialog", lambda dialog: dialog.accept("carol-new-password"))
    carol.get_by_test_id("user-password").click()
    expect(page.locator("#toast")).to_contain_text("carol has a new password")
    assert live.login("carol", "carol-password").status_code == 401
    assert live.login("carol", "carol-new-password").json()["user"]["role"] == "annotator"

    me = page.locator("[data-testid=user-row][data-user=lead]")
    me.get_by_test_id("user-role").select_option("reviewer")  # the only lead: refused
    expect(page.locator("#toast")).to_contain_text("only active lead")
    expect(me.get_by_test_id("user-role")).to_have_value("lead")


def test_lead_of_a_project_manages_its_members(
    page: Page, live: LiveServer, errors: PageErrors
) -> None:
    """A lead of this project only (an annotator account): members, not the whole team."""
    project = live.create_project("Members")
    api(live, "lead", "POST", "/api/users",
        json={"username": "dora", "password": "dora-password", "role": "annotator"})  # fmt: skip
    live.add_member(project["id"], "dora", "lead")
    api(live, "lead", "POST", "/api/users",
        json={"username": "erin", "password": "erin-password", "role": "annotator"})  # fmt: skip
    live.tokens["dora"] = live.login("dora", "dora-password").json()["token"]
    sign_in(page, live, "dora")
    page.goto(f"{live.base_url}/#/projects/{project['id']}/dashboard")
    expect(page.locator("[data-testid=member-row][data-user=dora] select")).to_have_value("lead")
    expect(page.get_by_test_id("people")).to_be_hidden()  # the team is for lead accounts

    page.get_by_test_id("add-member-name").fill("erin")
    page.get_by_test_id("add-member-role").select_option("reviewer")
    page.get_by_test_id("add-member-submit").click()
    expect(page.locator("#toast")).to_contain_text("erin is a member, as reviewer")
    erin = page.locator("[data-testid=member-row][data-user=erin]")
    expect(erin.get_by_test_id("member-role")).to_have_value("reviewer")
    erin.get_by_test_id("member-role").select_option("annotator")
    expect(page.locator("#toast")).to_contain_text("erin is annotator in this project")
    members = f"/api/projects/{project['id']}/members"
    roles = {m["username"]: m["role"] for m in api(live, "dora", "GET", members)}
    assert roles["erin"] == "annotator" and roles["dora"] == "lead"

    page.once("dialog", lambda dialog: dialog.accept())
    erin.get_by_test_id("member-remove").click()
    expect(page.locator("#toast")).to_contain_text("erin is no longer a member")
    expect(erin).to_have_count(0)
    assert "erin" not in {m["username"] for m in api(live, "dora", "GET", members)}
    screenshot(page, "dashboard-members")
