"""A project's dataset statistics: the numbers of the tracks an export would write, and their
histograms as a PNG.

The videos and tracks are those ``server.datasets.export`` selects (same rules, same
``skipped`` and ``note``); the statistics themselves are ``model.tapvid``'s.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from model.tapvid import DatasetStats, video_stats
from server.datasets.export import empty_note, load_tracks, select_videos
from server.schemas.exports import TrackSelection


def _distribution(values: np.ndarray) -> dict[str, Any]:
    values = np.asarray(values, dtype=np.float64)
    values = values[~np.isnan(values)]
    if not values.size:
        return {"count": 0, "mean": None, "median": None, "min": None, "max": None}
    return {
        "count": int(values.size),
        "mean": float(values.mean()),
        "median": float(np.median(values)),
        "min": float(values.min()),
        "max": float(values.max()),
    }


def project_stats(
    session: Session, *, project_id: int, tracks: TrackSelection
) -> tuple[dict[str, Any], DatasetStats]:
    """The statistics of the tracks export would write (JSON-ready), and for ``plot_stats``.

    Diameters are fractions of the image (``model.tapvid.stats``); clusters use the paper's
    agglomerative method at the 256x256 scale.
    """
    chosen, skipped = select_videos(session, project_id=project_id, tracks=tracks, video_ids=None)
    per_video, videos = [], []
    for video in chosen:
        track_ids, points, occluded = load_tracks(session, video, tracks)
        stats = video_stats(video.name, points / (video.width, video.height), occluded)
        videos.append(stats)
        per_video.append(
            {
                "video_id": video.id,
                "name": video.name,
                "points": stats.n_points,
                "clusters": stats.n_clusters,
                "track_ids": track_ids,
                "diameter": [None if np.isnan(d) else float(d) for d in stats.diameters],
                "segments": [int(s) for s in stats.segments],
                "occluded_fraction": [float(f) for f in stats.occluded_fraction],
                "cluster": [int(c) for c in stats.cluster_labels],
            }
        )
    dataset = DatasetStats(tuple(videos))
    summary = {
        "project_id": project_id,
        "tracks": tracks,
        "note": None if chosen else empty_note(tracks),
        "videos": len(chosen),
        "points": int(dataset.points_per_video.sum()),
        "points_per_video": _distribution(dataset.points_per_video),
        "diameter": _distribution(dataset.diameters),
        "segments": _distribution(dataset.segments),
        "occluded_fraction": _distribution(dataset.occluded_fraction),
        "clusters_per_video": _distribution(dataset.clusters_per_video),
        "skipped": skipped,
        "per_video": per_video,
    }
    return summary, dataset


def stats_png(dataset: DatasetStats) -> bytes:
    """The statistics' histograms as PNG bytes (``model.tapvid.plots.plot_stats``)."""
    from model.tapvid.plots import plot_stats  # matplotlib only when a plot is asked for

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "stats.png"
        plot_stats(dataset, path)
        return path.read_bytes()
