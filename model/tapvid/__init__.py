"""TAP-Vid in pure numpy: query sampling, metrics, the pickle formats and dataset statistics.

Importable without torch (it needs numpy and OpenCV only), so the server and the benchmark
scripts can evaluate and export without the model. Modules:

- ``queries``: ``sample_queries_strided`` / ``sample_queries_first`` (evaluation protocols).
- ``metrics``: ``compute_tapvid_metrics`` and ``average_over_videos``.
- ``formats``: the three pickle formats, their validation rules and ``read_dataset``.
- ``writers``: ``DavisWriter``, ``KineticsWriter``, ``RgbStackingWriter`` (streaming
  exports) and the fill rule for occluded frames, ``fill_occluded``.
- ``errors``: ``TapVidFormatError``.

Coordinates follow DESIGN.md: points are ``(x, y)``, query points ``(t, y, x)``.
"""

from model.tapvid.errors import TapVidFormatError
from model.tapvid.formats import COORD_TOLERANCE, FORMATS, read_dataset
from model.tapvid.metrics import (
    METRIC_KEYS,
    THRESHOLDS,
    average_over_videos,
    compute_tapvid_metrics,
)
from model.tapvid.queries import sample_queries_first, sample_queries_strided
from model.tapvid.writers import (
    WRITERS,
    DavisWriter,
    KineticsWriter,
    RgbStackingWriter,
    fill_occluded,
)

__all__ = [
    "COORD_TOLERANCE",
    "FORMATS",
    "METRIC_KEYS",
    "THRESHOLDS",
    "WRITERS",
    "DavisWriter",
    "KineticsWriter",
    "RgbStackingWriter",
    "TapVidFormatError",
    "average_over_videos",
    "compute_tapvid_metrics",
    "fill_occluded",
    "read_dataset",
    "sample_queries_first",
    "sample_queries_strided",
]
