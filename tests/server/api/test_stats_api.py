"""Dataset statistics over HTTP on a small hand-made project: diameters, segments,
occlusion, the paper's trajectory clusters, and the PNG figure."""

from __future__ import annotations

import math

import pytest

from tests.live import LiveServer

W, H = 64, 48
A = [{"t": 0, "x": 0, "y": 0, "kind": "ENTER"}, {"t": 19, "x": 64, "y": 0, "kind": "EXIT"}]
B = [{**kf, "y": 24} for kf in A]  # A moved down: the same motion, so the same cluster
C = [  # two segments, 6 frames visible: too few shared with A or B to join their cluster
    {"t": 0, "x": 32, "y": 24, "kind": "ENTER"},
    {"t": 4, "x": 32, "y": 24, "kind": "EXIT"},
    {"t": 10, "x": 10, "y": 10, "kind": "ENTER"},
    {"t": 10, "x": 10, "y": 10, "kind": "EXIT"},
]
D: list[dict] = []  # never visible: never exported, so not in the statistics either


def test_stats_of_hand_made_tracks(service: LiveServer, video: dict) -> None:
    with service.client("annotator") as client:
        ids = [
            client.post(f"/api/videos/{video['id']}/tracks", json={"keyframes": kfs}).json()["id"]
            for kfs in (A, B, C, D)
        ]
    url = f"/api/projects/{service.project_id}/stats"
    with service.client("lead") as client:
        accepted = client.get(url).json()
        stats = client.get(url, params={"tracks": "all"}).json()
        plot = client.get(f"{url}/plot", params={"tracks": "all"})
        empty_plot = client.get(f"{url}/plot")
        assert client.get(url, params={"tracks": "some"}).status_code == 422
        assert client.get("/api/projects/999/stats").status_code == 404

    assert accepted["videos"] == 0 and accepted["per_video"] == []
    assert "no video has accepted tracks" in accepted["note"]
    assert accepted["points_per_video"]["count"] == 0

    assert (stats["tracks"], stats["videos"], stats["points"], stats["note"]) == ("all", 1, 3, None)
    [one] = stats["per_video"]
    assert one["track_ids"] == ids[:3] and one["points"] == 3
    c_diameter = math.hypot(22 / W, 14 / H)
    assert one["diameter"] == [pytest.approx(1.0), pytest.approx(1.0), pytest.approx(c_diameter)]
    assert one["segments"] == [1, 1, 2]
    assert one["occluded_fraction"] == [0.0, 0.0, pytest.approx(0.7)]
    assert one["cluster"] == [0, 0, 1] and one["clusters"] == 2
    assert stats["diameter"]["count"] == 3
    assert stats["diameter"]["max"] == pytest.approx(1.0)
    assert stats["segments"]["mean"] == pytest.approx(4 / 3)
    assert stats["clusters_per_video"]["median"] == 2

    for response in (plot, empty_plot):
        assert response.status_code == 200 and response.headers["content-type"] == "image/png"
        assert response.content.startswith(b"\x89PNG")
