"""Dataset statistics bodies (``/api/projects/{id}/stats``): per project and per video."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from server.schemas.exports import TrackSelection


class Distribution(BaseModel):
    count: int
    mean: float | None
    median: float | None
    min: float | None
    max: float | None


class VideoStatsPublic(BaseModel):
    video_id: int
    name: str
    points: int
    clusters: int
    track_ids: list[int]
    diameter: list[float | None]
    segments: list[int]
    occluded_fraction: list[float]
    cluster: list[int]


class ProjectStatsPublic(BaseModel):
    project_id: int
    tracks: TrackSelection
    note: str | None
    videos: int
    points: int
    points_per_video: Distribution
    diameter: Distribution
    segments: Distribution
    occluded_fraction: Distribution
    clusters_per_video: Distribution
    skipped: list[dict[str, Any]]
    per_video: list[VideoStatsPublic]
