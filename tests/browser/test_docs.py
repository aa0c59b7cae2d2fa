"""/docs in Chromium, under the app's CSP: Swagger UI renders every operation from the
server's own files, with no console error (a blocked script or style would be one), and an
operation shows its error responses as ``{"detail": "string"}``."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.browser.conftest import PageErrors, screenshot
from tests.live import LiveServer


def test_swagger_ui_renders_under_the_csp(page: Page, live: LiveServer, errors: PageErrors) -> None:
    fetched: list[str] = []
    page.on("request", lambda request: fetched.append(request.url))
    page.goto(f"{live.base_url}/docs")
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("tapvid-annotator")
    operations = page.locator(".opblock")
    expect(operations.first).to_be_visible()
    assert operations.count() > 50
    project = page.locator("#operations-projects-get_project_api_projects__project_id__get")
    project.locator(".opblock-summary").click()
    responses = project.locator(".responses-table")
    expect(responses).to_contain_text("422")
    expect(responses).to_contain_text('"detail": "string"')
    screenshot(page, "docs")
    outside = [url for url in fetched if not url.startswith(f"{live.base_url}/")]
    assert outside == [], "the page fetched from elsewhere"
    assert f"{live.base_url}/docs/assets/swagger-ui-bundle.js" in fetched
