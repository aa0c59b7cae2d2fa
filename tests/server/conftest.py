"""Fixtures for API tests: a ready 20-frame 64x48 video in the seeded service."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.live import LiveServer
from tests.media_samples import make_frames, write_png_zip


@pytest.fixture
def video(service: LiveServer, tmp_path: Path) -> dict:
    source = write_png_zip(make_frames(20, 48, 64), tmp_path / "clip.zip")
    response = service.upload(source)
    assert response.status_code == 202, response.text
    video = service.wait_video(response.json()["id"])
    assert video["status"] == "ready", video
    return video
