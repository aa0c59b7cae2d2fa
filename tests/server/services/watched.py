"""A real local media store that lets a test act at the moment an upload's file is stored:
for the tests of ``services.videos`` and ``services.imports``, which store a file between
two transactions."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from server.media.local import LocalMedia


class WatchedMedia(LocalMedia):
    """The local media store, calling ``during(row_id)`` as it stores a video's or an
    import's file (before storing it)."""

    def __init__(self, root: Path, during: Callable[[int], None]) -> None:
        super().__init__(root)
        self.during = during

    def store_source(self, video_id: int, upload: Path, suffix: str) -> None:
        self.during(video_id)
        super().store_source(video_id, upload, suffix)

    def store_import(self, import_id: int, upload: Path, name: str) -> None:
        self.during(import_id)
        super().store_import(import_id, upload, name)
