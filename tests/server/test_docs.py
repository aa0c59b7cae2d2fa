"""Docs that must match the code: the settings page and the README's two commands."""

from pathlib import Path

from server.config import settings_markdown

ROOT = Path(__file__).resolve().parents[2]


def test_settings_page_lists_every_setting() -> None:
    assert (ROOT / "docs" / "settings.md").read_text() == settings_markdown(), (
        "regenerate with: tapvid-annotator settings --markdown > docs/settings.md"
    )


def test_readme_shows_the_two_commands() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "make demo" in readme and "make test" in readme
