"""Blind double annotation is a dependency, so a route cannot forget it.

``services.visibility`` decides what a user may see or edit of a track, a video and a project
while a video is annotated blind; ``server.api.deps`` applies it (``VisibleTrack``,
``EditableTrack``, ``ReviewerOnVisibleTrack``, ``CreatorOnVideo``, ``CreatorOnSuggestion``,
``VisibleVideo``, ``LeadSeesProject``, ``LeadSeesExport``: ``deps.VISIBILITY``). These tests
walk every route the app mounts: a new route on a track, on a video or its frames, or one that
answers with tracks, fails here until it declares the check (or, for a video route that shows
no track, says why below). ``test_double_api.py`` tests what the checks answer.
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from pydantic import BaseModel

from server.api import routes
from server.api.deps import VISIBILITY
from server.api.routes import ROUTERS
from server.app import create_app
from server.config import Settings
from server.schemas.tracks import TrackPublic

# Routes on a video (or its frames) that show none of its tracks, and why.
SHOWS_NO_TRACKS = {
    ("GET", "/videos/{video_id}"): "the video's size and processing state",
    ("DELETE", "/videos/{video_id}"): "a lead deletes the video",
    ("GET", "/videos/{video_id}/frames/{t}"): "a frame's pixels",
    ("POST", "/videos/{video_id}/objects"): "stage-1 objects are boxes, not tracks",
    ("GET", "/videos/{video_id}/objects"): "stage-1 objects are boxes, not tracks",
    ("POST", "/videos/{video_id}/interpolate"): "a preview of the caller's own keyframes",
    ("POST", "/videos/{video_id}/prelabels"): "queues the model on the caller's points",
    ("GET", "/videos/{video_id}/suggestions"): "the model's predictions, not people's tracks",
    ("GET", "/suggestions/{suggestion_id}"): "a prediction, and the id of the track it became",
    ("POST", "/videos/{video_id}/double"): "a lead marks the video",
    ("DELETE", "/videos/{video_id}/double"): "a lead unmarks the video",
}
# Exports and statistics show every track of the project: a blind annotator sees none.
PROJECT_WIDE = ("/projects/{project_id}/exports", "/projects/{project_id}/stats", "/exports/")
# ... but for these, which check by hand (the download authenticates by a link's key too).
PROJECT_BY_HAND = {("GET", "/exports/{export_id}/download"): "visibility.check_sees_project("}
# Lead-only reads of an export's row; they show no track.
PROJECT_NO_TRACKS = {("GET", "/exports/{export_id}"), ("DELETE", "/exports/{export_id}")}


def operations() -> Iterator[tuple[str, APIRoute]]:
    for router, _ in ROUTERS:
        for route in router.routes:
            assert isinstance(route, APIRoute), route
            for method in sorted(route.methods):
                yield method, route


def calls(dependant: Dependant) -> Iterator[Callable[..., Any]]:
    for dependency in dependant.dependencies:
        if dependency.call is not None:
            yield dependency.call
        yield from calls(dependency)


def checks(route: APIRoute) -> set[str]:
    """What the route's dependencies check of the policy: "track", "video", "project"."""
    return {VISIBILITY[call] for call in calls(route.dependant) if call in VISIBILITY}


def mentions(annotation: Any, model: type[BaseModel], seen: set[Any] | None = None) -> bool:
    """Whether a response model is, holds or lists ``model``."""
    seen = set() if seen is None else seen
    if annotation is model:
        return True
    if annotation in seen:
        return False
    seen.add(annotation)
    if inspect.isclass(annotation) and issubclass(annotation, BaseModel):
        return any(mentions(f.annotation, model, seen) for f in annotation.model_fields.values())
    return any(mentions(arg, model, seen) for arg in typing.get_args(annotation))


def test_the_app_mounts_the_routers_walked_here(tmp_path: Path) -> None:
    settings = Settings.from_env(
        env={},
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path}/t.sqlite3",
        argon2_time_cost=1,
        argon2_memory_kib=8192,
    )
    document = create_app(settings, run_workers=False).openapi()
    mounted = {
        (method.upper(), path) for path, item in document["paths"].items() for method in item
    }
    walked = {(method, "/api" + route.path) for method, route in operations()}
    assert mounted == walked


def test_every_track_route_checks_the_track() -> None:
    track_routes = [(m, r) for m, r in operations() if "{track_id}" in r.path]
    assert len(track_routes) >= 12
    for method, route in track_routes:
        assert "track" in checks(route), (
            f"{method} {route.path} must take VisibleTrack or EditableTrack (server.api.deps)"
        )


def test_every_route_that_answers_with_tracks_checks_them() -> None:
    answering = [(m, r) for m, r in operations() if mentions(r.response_model, TrackPublic)]
    assert {(m, r.path) for m, r in answering} >= {
        ("GET", "/videos/{video_id}/tracks"),
        ("POST", "/tracks/{track_id}/review"),
    }
    for method, route in answering:
        assert checks(route) & {"track", "video"}, f"{method} {route.path} shows tracks unchecked"


@pytest.mark.parametrize("resource", ["{video_id}", "{suggestion_id}"])
def test_every_video_and_frame_route_checks_the_video_or_says_why_not(resource: str) -> None:
    found = [(m, r) for m, r in operations() if resource in r.path]
    assert found
    for method, route in found:
        if (method, route.path) in SHOWS_NO_TRACKS:
            assert not checks(route) & {"track", "video"}, f"{method} {route.path}: update the list"
            continue
        assert checks(route) & {"video", "track"}, (
            f"{method} {route.path} must take VisibleVideo or CreatorOnVideo (server.api.deps),"
            " or be listed in SHOWS_NO_TRACKS with the reason it shows no track"
        )
    listed = {(m, r.path) for m, r in found}
    assert {key for key in SHOWS_NO_TRACKS if resource in key[1]} <= listed


def test_exports_and_statistics_check_the_project() -> None:
    found = [(m, r) for m, r in operations() if r.path.startswith(PROJECT_WIDE)]
    assert len(found) >= 5
    for method, route in found:
        key = (method, route.path)
        if key in PROJECT_NO_TRACKS:
            continue
        if key in PROJECT_BY_HAND:
            assert PROJECT_BY_HAND[key] in inspect.getsource(route.endpoint), key
            continue
        assert "project" in checks(route), f"{method} {route.path} must take LeadSeesProject"


def test_no_route_applies_the_track_policy_by_hand() -> None:
    """The track and video checks live in the dependencies only."""
    for path in Path(routes.__file__).parent.glob("*.py"):
        source = path.read_text()
        for name in ("check_visible(", "check_editable(", "hidden_tracks(", "check_may_create("):
            assert name not in source, f"{path.name} calls {name} by hand: use server.api.deps"
