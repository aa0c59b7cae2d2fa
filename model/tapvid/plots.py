"""PNG histograms of dataset statistics (the paper's trajectory-statistics figure).

Kept out of ``model.tapvid``'s namespace so importing the package never loads matplotlib.
Uses matplotlib's object-oriented ``Figure`` (Agg canvas), so no GUI backend or global
pyplot state is involved and it is safe in server jobs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from model.tapvid.stats import DatasetStats


def plot_stats(stats: DatasetStats, path: str | Path) -> None:
    """Write a PNG to ``path`` with histograms of points per video, trajectory diameter
    (fraction of the image), visible segments per track, occluded fraction per track and
    trajectory clusters per video."""
    panels = [
        ("Points per video", stats.points_per_video, "points"),
        ("Trajectory diameter", stats.diameters[~np.isnan(stats.diameters)], "fraction of image"),
        ("Trajectory segments", stats.segments, "visible segments per track"),
        ("Occlusion", stats.occluded_fraction, "fraction of frames occluded"),
        ("Trajectory clusters", stats.clusters_per_video, "clusters per video"),
    ]
    figure = Figure(figsize=(4 * len(panels), 3.2), layout="constrained")
    for axes, (title, values, label) in zip(figure.subplots(1, len(panels)), panels, strict=True):
        integer = values.dtype.kind == "i"
        bins = np.arange(values.min(), values.max() + 2) - 0.5 if integer and values.size else 20
        axes.hist(values, bins=bins)
        axes.set_title(title)
        axes.set_xlabel(label)
        axes.set_ylabel("count")
    figure.savefig(path, format="png", dpi=100)
