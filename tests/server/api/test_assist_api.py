"""The track assist over HTTP: an uploaded synthetic video gets flow, saved tracks follow it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from scenes.gentle import make_video
from scenes.render import write_video
from server.config import Settings
from tests.live import LiveServer

N_FRAMES, SIZE, GAP = 48, 128, 20


@pytest.fixture
def settings(settings: Settings) -> Settings:
    return dataclasses.replace(settings, flow_engine="dis")  # tests/server turns it off


def test_saved_tracks_follow_the_ground_truth_through_the_flow(
    service: LiveServer, tmp_path: Path
) -> None:
    video = make_video(7, N_FRAMES, SIZE, SIZE, n_objects=2, exiting_objects=0, shake=3.0)
    write_video(video, tmp_path / "synthetic.mp4")
    response = service.upload(tmp_path / "synthetic.mp4")
    assert response.status_code == 202, response.text
    video_id = response.json()["id"]
    assert service.wait_video(video_id)["status"] == "ready"
    state = service.wait_video(video_id, field="flow_status")
    assert (state["flow_status"], state["flow_progress"]) == ("ready", 1.0), state
    assert state["flow_engine"] == "dis-medium"  # what computed it, the preset resolved

    # Background points visible throughout; the camera shakes hard under them (3x the
    # default), so straight lines between clicks 20 frames apart miss by pixels.
    truth = video.sample_tracks(12, np.random.default_rng(1), object_fraction=0, query_frame=0)
    keep = [i for i in range(12) if not truth.occluded[i].any()][:4]
    assert len(keep) >= 2, "the synthetic scene hides too many background points"
    frames = list(range(0, N_FRAMES, GAP)) + [N_FRAMES - 1]
    errors: dict[str, list[float]] = {"assist": [], "paper": [], "linear": []}
    with service.client("annotator") as client:
        for i in keep:
            points = truth.points[i]
            keyframes = [
                {"t": t, "x": float(points[t, 0]), "y": float(points[t, 1]), "kind": kind}
                for t, kind in zip(
                    frames, ["ENTER"] + ["MOVE"] * (len(frames) - 2) + ["EXIT"], strict=True
                )
            ]
            saved_points = {}
            for mode in errors:
                saved = client.post(
                    f"/api/videos/{video_id}/tracks",
                    json={"keyframes": keyframes, "interpolation": mode},
                )
                assert saved.status_code == 201, saved.text
                track = saved.json()
                assert track["method"] == mode and track["note"] is None, track
                saved_points[mode] = track["points"]
                dense = np.array(track["points"], dtype=np.float64)
                errors[mode].append(float(np.linalg.norm(dense - points, axis=1).mean()))
            preview = client.post(
                f"/api/videos/{video_id}/interpolate", json={"keyframes": keyframes}
            ).json()
            assert preview["points"] == saved_points["assist"]  # the default, as saved
    mean = {mode: float(np.mean(e)) for mode, e in errors.items()}
    message = ", ".join(f"{mode} {m:.2f} px" for mode, m in mean.items())
    assert mean["paper"] < 0.5 * mean["linear"], message
    assert mean["assist"] < 0.5 * mean["linear"], message
    assert mean["assist"] < mean["paper"], message  # sub-pixel, where paper rounds to pixels


def test_hints_are_those_of_the_stored_track_on_the_stored_flow(
    service: LiveServer, tmp_path: Path
) -> None:
    from assist.hints import click_hints
    from assist.keyframes import parse_keyframes
    from assist.track import propagate
    from opticalflow.store import FlowStore

    video = make_video(3, N_FRAMES, SIZE, SIZE, n_objects=2, exiting_objects=1)
    write_video(video, tmp_path / "synthetic.mp4")
    video_id = service.upload(tmp_path / "synthetic.mp4").json()["id"]
    assert service.wait_video(video_id)["status"] == "ready"
    assert service.wait_video(video_id, field="flow_status")["flow_status"] == "ready"
    keyframes = [
        {"t": 0, "x": 40.0, "y": 50.0, "kind": "ENTER"},
        {"t": 20, "x": 44.0, "y": 52.0, "kind": "MOVE"},  # open: the flow carries it on
    ]
    with service.client("annotator") as client:
        track = client.post(f"/api/videos/{video_id}/tracks", json={"keyframes": keyframes})
        hints = client.get(f"/api/tracks/{track.json()['id']}/hints")
        assert client.get("/api/tracks/999/hints").status_code == 404
    assert hints.status_code == 200, hints.text
    got, stored = hints.json(), track.json()
    assert got["note"] is None and len(got["doubt"]) == N_FRAMES
    assert got["doubt"][0] == got["doubt"][20] == 0.0  # a click has no doubt
    flow = FlowStore.open(service.app.state.tapvid.media.flow_location(video_id))
    assert sorted(flow.skips) == [16]  # the default TAPVID_FLOW_SKIPS, stored at ingest
    points = np.array([p if p else (np.nan, np.nan) for p in stored["points"]], float)
    after = propagate(flow, (44.0, 52.0), 20, N_FRAMES - 1)  # the open end, skips and all
    np.testing.assert_allclose(points[20:], after, atol=1e-9)
    expected = click_hints(
        flow,
        points,
        np.array(stored["occluded"]),
        parse_keyframes(keyframes, N_FRAMES, SIZE, SIZE),
    )
    assert (got["doubt"], got["next_click"], got["exits"]) == (
        expected.doubt,
        expected.next_click,
        expected.exits,
    )
