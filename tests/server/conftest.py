"""Fixtures for API tests: a ready 20-frame 64x48 video in the seeded service."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from server.config import Settings
from tests.live import LiveServer
from tests.media_samples import make_frames, write_png_zip


@pytest.fixture
def settings(settings: Settings) -> Settings:
    """API tests run without flow (tracks interpolate linearly, as they always could), so
    their expected points do not depend on a background job's timing; the assist's own API
    test (``test_assist_api.py``) turns it back on."""
    return dataclasses.replace(settings, flow_engine="off")


@pytest.fixture
def video(service: LiveServer, tmp_path: Path) -> dict:
    source = write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip")
    response = service.upload(source)
    assert response.status_code == 202, response.text
    video = service.wait_video(response.json()["id"])
    assert video["status"] == "ready", video
    return video
