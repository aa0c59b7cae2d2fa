"""Settings read from the environment: the flow's engine and skip intervals are checked when
the settings are made, so a bad value stops the service at start, saying what is wrong."""

from __future__ import annotations

import pytest

from server.config import Settings


def test_skip_intervals_are_read_sorted_and_checked() -> None:
    assert Settings().skip_intervals == (16,)
    assert Settings.from_env({"TAPVID_FLOW_SKIPS": "16, 4,4"}).skip_intervals == (4, 16)
    assert Settings.from_env({"TAPVID_FLOW_SKIPS": ""}).skip_intervals == ()
    for bad in ("1", "4,x", "-4", "2.5"):
        with pytest.raises(ValueError, match="flow_skips"):
            Settings.from_env({"TAPVID_FLOW_SKIPS": bad})


def test_the_flow_engine_is_checked_when_the_settings_are_made() -> None:
    assert Settings.from_env({"TAPVID_FLOW_ENGINE": "deepflow"}).flow_engine == "deepflow"
    assert Settings.from_env({"TAPVID_FLOW_ENGINE": "off"}).flow_engine == "off"
    with pytest.raises(ValueError, match="flow_engine: unknown flow engine 'raft'; known: "):
        Settings.from_env({"TAPVID_FLOW_ENGINE": "raft"})
