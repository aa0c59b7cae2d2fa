"""TAP-Vid in pure numpy: query sampling, metrics, the pickle formats and dataset statistics.

Importable without torch (it needs numpy and OpenCV only), so the server and the benchmark
scripts can evaluate and export without the model. Modules:

- ``queries``: ``sample_queries_strided`` / ``sample_queries_first`` (evaluation protocols).
- ``metrics``: ``compute_tapvid_metrics`` and ``average_over_videos``.
- ``errors``: ``TapVidFormatError``.

Coordinates follow DESIGN.md: points are ``(x, y)``, query points ``(t, y, x)``.
"""

from model.tapvid.metrics import (
    METRIC_KEYS,
    THRESHOLDS,
    average_over_videos,
    compute_tapvid_metrics,
)
from model.tapvid.queries import sample_queries_first, sample_queries_strided

__all__ = [
    "METRIC_KEYS",
    "THRESHOLDS",
    "average_over_videos",
    "compute_tapvid_metrics",
    "sample_queries_first",
    "sample_queries_strided",
]
