"""Browser fixtures: the real server (SQLite), Debian's Chromium driven by Playwright.

Every page fails its test on a page error or a console error. Screenshots go to
``build/screenshots/`` (ignored by git); the path is printed so a person can look at them.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, ConsoleMessage, Page, sync_playwright

from scenes.gentle import make_video
from scenes.render import write_video
from server.config import Settings
from tests.conftest import FAST_KDF
from tests.live import LiveServer

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SCREENSHOTS = Path(__file__).resolve().parents[2] / "build" / "screenshots"
N_FRAMES, WIDTH, HEIGHT = 60, 320, 240


@pytest.fixture(scope="session")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """One server for the browser suite, seeded with users and a project."""
    root = tmp_path_factory.mktemp("browser")
    settings = Settings.from_env(
        env={},
        data_dir=root / "data",
        database_url=f"sqlite:///{root / 'tapvid.sqlite3'}",
        # The client is under test here, not the assist: with flow the tests' off-track
        # clicks make each save a multi-second solve (issue 3's open item), and whether a
        # save is linear or assisted would depend on when the flow job finishes.
        flow_engine="off",
        **FAST_KDF,
    )
    with LiveServer(settings) as server:
        server.seed()
        yield server


@pytest.fixture(scope="session")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("media") / "scene.mp4"
    write_video(make_video(seed=7, n_frames=N_FRAMES, height=HEIGHT, width=WIDTH), path)
    return path


@pytest.fixture
def video(live: LiveServer, clip: Path) -> dict[str, Any]:
    """A fresh ready video per test, so tests never see each other's tracks."""
    response = live.upload(clip)
    assert response.status_code in (201, 202), response.text
    ready = live.wait_video(response.json()["id"])
    assert ready["status"] == "ready", ready
    return ready


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    with sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


class PageErrors:
    """Collects page errors and console errors; the test fails if any were seen."""

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.allowed_statuses: set[int] = set()

    def allow_http(self, status: int) -> None:
        """A test that provokes an HTTP error on purpose (a 409) says so; Chromium logs it."""
        self.allowed_statuses.add(status)

    def console(self, message: ConsoleMessage) -> None:
        if message.type != "error":
            return
        for status in self.allowed_statuses:
            if f"the server responded with a status of {status}" in message.text:
                return
        self.errors.append(f"console: {message.text} ({message.location})")

    def page_error(self, error: Exception) -> None:
        self.errors.append(f"page error: {error}")


def open_page(browser: Browser, errors: PageErrors, width: int, height: int) -> Page:
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    page.on("console", errors.console)
    page.on("pageerror", errors.page_error)
    page.set_default_timeout(10_000)
    return page


@pytest.fixture
def errors() -> Iterator[PageErrors]:
    seen = PageErrors()
    yield seen
    assert not seen.errors, "\n".join(seen.errors)


@pytest.fixture
def page(browser: Browser, errors: PageErrors) -> Iterator[Page]:
    page = open_page(browser, errors, 1400, 860)
    yield page
    page.context.close()


def screenshot(page: Page, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path))
    print(f"screenshot: {path}")
    return path
