"""TAP-Vid in pure numpy: query sampling, metrics, the pickle formats and dataset statistics.

Importable without torch (it needs numpy and OpenCV only), so the server and the benchmark
scripts can evaluate and export without the model. Modules:

- ``queries``: ``sample_queries_strided`` / ``sample_queries_first`` (evaluation protocols).
- ``metrics``: ``compute_tapvid_metrics`` and ``average_over_videos``.
- ``formats``: the three pickle formats, their validation rules and ``read_dataset``.
- ``writers``: ``DavisWriter``, ``KineticsWriter``, ``RgbStackingWriter`` (streaming
  exports) and the fill rule for occluded frames, ``fill_occluded``.
- ``agreement``: ``agreement``, the paper's inter-rater table for two annotations.
- ``stats``: dataset statistics (diameters, segments, occlusion, trajectory clusters).
- ``plots``: ``plot_stats`` PNG histograms (import it from ``model.tapvid.plots``; it is not
  re-exported here so that importing this package never loads matplotlib).
- ``errors``: ``TapVidFormatError``.

Coordinates follow DESIGN.md: points are ``(x, y)``, query points ``(t, y, x)``.
"""

from model.tapvid.agreement import AGREEMENT_KEYS, agreement
from model.tapvid.errors import TapVidFormatError
from model.tapvid.formats import COORD_TOLERANCE, FORMATS, read_dataset
from model.tapvid.metrics import (
    EVAL_SIZE,
    METRIC_KEYS,
    THRESHOLDS,
    average_over_videos,
    compute_tapvid_metrics,
)
from model.tapvid.queries import sample_queries_first, sample_queries_strided
from model.tapvid.stats import (
    DatasetStats,
    VideoStats,
    cluster_trajectories,
    dataset_stats,
    occluded_fractions,
    trajectory_diameters,
    trajectory_distances,
    video_stats,
    visible_segments,
)
from model.tapvid.writers import (
    WRITERS,
    DavisWriter,
    KineticsWriter,
    RgbStackingWriter,
    fill_occluded,
)

__all__ = [
    "AGREEMENT_KEYS",
    "COORD_TOLERANCE",
    "EVAL_SIZE",
    "FORMATS",
    "METRIC_KEYS",
    "THRESHOLDS",
    "WRITERS",
    "DatasetStats",
    "DavisWriter",
    "KineticsWriter",
    "RgbStackingWriter",
    "TapVidFormatError",
    "VideoStats",
    "agreement",
    "average_over_videos",
    "cluster_trajectories",
    "compute_tapvid_metrics",
    "dataset_stats",
    "fill_occluded",
    "occluded_fractions",
    "read_dataset",
    "sample_queries_first",
    "sample_queries_strided",
    "trajectory_diameters",
    "trajectory_distances",
    "video_stats",
    "visible_segments",
]
