"""The hand labels of ``benchmarks/real_clips.py`` (``benchmarks/data/real_labels.json``) are
well formed, without the clips: every track on a known clip and of a known kind, its labels
sorted by frame, on frames the clip has, inside the frame, either a point or
``occluded: true``, with a visible first label (the pre-label query) and enough visible
labels between clicks to measure at every spacing the benchmark uses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

LABELS = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "real_labels.json"
DOC = json.loads(LABELS.read_text())
KINDS = {"head", "fast", "static", "occluded"}


def test_clips_and_kinds_are_described() -> None:
    assert set(DOC["kinds"]) == KINDS
    for clip in DOC["clips"].values():
        assert {"n_frames", "width", "height"} <= set(clip)
    names = [track["name"] for track in DOC["tracks"]]
    assert len(names) == len(set(names))
    assert KINDS <= {track["kind"] for track in DOC["tracks"]}


@pytest.mark.parametrize("track", DOC["tracks"], ids=lambda track: track["name"])
def test_track_labels_are_in_bounds_and_sorted(track: dict) -> None:
    clip = DOC["clips"][track["clip"]]
    assert track["kind"] in KINDS and track["description"]
    labels = track["labels"]
    frames = [label["t"] for label in labels]
    assert frames == sorted(set(frames)), "labels sorted by frame, one per frame"
    assert all(isinstance(t, int) and 0 <= t < clip["n_frames"] for t in frames)
    for label in labels:
        if label.get("occluded"):
            assert set(label) == {"t", "occluded"} and label["occluded"] is True
        else:
            assert set(label) == {"t", "x", "y"}
            assert 0 <= label["x"] < clip["width"] and 0 <= label["y"] < clip["height"]
    assert not labels[0].get("occluded"), "the first label is the pre-label query"
    visible = [label for label in labels if not label.get("occluded")]
    assert len(visible) >= 8
    if track["kind"] == "occluded":
        assert any(label.get("occluded") for label in labels)
