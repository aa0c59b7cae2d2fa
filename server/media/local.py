"""The media store in a local folder (the default): ``TAPVID_MEDIA_DIR``, else
``DATA_DIR/media``. Every path is built here and checked to stay inside the folder; the
jobs' "working" folders are the media folders themselves, so nothing is copied."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from server.media.store import MediaStore, Progress, StoredFile, frame_name, safe_name

CHUNK = 1 << 20


class LocalMedia(MediaStore):
    def __init__(self, root: Path) -> None:
        super().__init__(root)
        self.root = self.scratch
        (self.root / "videos").mkdir(parents=True, exist_ok=True)

    def _inside(self, path: Path) -> Path:
        resolved = path.resolve()
        if not resolved.is_relative_to(self.root):
            raise ValueError(f"path {path} is outside the storage root")
        return resolved

    def check(self) -> None:
        pass  # the folders were made above

    # --- paths (this backend's own) -------------------------------------------------------

    def video_dir(self, video_id: int) -> Path:
        return self._inside(self.root / "videos" / str(int(video_id)))

    def frames_dir(self, video_id: int) -> Path:
        return self.video_dir(video_id) / "frames"

    def frame_path(self, video_id: int, t: int, ext: str = "jpg") -> Path:
        return self.frames_dir(video_id) / frame_name(t, ext)

    def source_path(self, video_id: int) -> Path | None:
        found = sorted(self.video_dir(video_id).glob("source*"))
        return found[0] if found else None

    def export_dir(self, export_id: int) -> Path:
        return self._inside(self.root / "exports" / str(int(export_id)))

    def import_dir(self, import_id: int) -> Path:
        return self._inside(self.root / "imports" / str(int(import_id)))

    # --- videos -----------------------------------------------------------------------------

    def store_source(self, video_id: int, upload: Path, suffix: str) -> None:
        folder = self.video_dir(video_id)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        os.replace(upload, folder / safe_name(f"source{suffix}"))

    @contextmanager
    def fetch_source(self, video_id: int) -> Iterator[Path]:
        source = self.source_path(video_id)
        if source is None:
            raise FileNotFoundError("the uploaded file is missing from the media store")
        yield source

    def remove_video(self, video_id: int) -> None:
        shutil.rmtree(self.video_dir(video_id), ignore_errors=True)

    # --- frames -----------------------------------------------------------------------------

    @contextmanager
    def writing_frames(self, video_id: int, on_progress: Progress | None = None) -> Iterator[Path]:
        yield self.frames_dir(video_id)  # the decoder writes frames.partial/, then renames it

    def store_frames(
        self, video_id: int, folder: Path, on_progress: Progress | None = None
    ) -> None:
        target = self.frames_dir(video_id)
        if folder.resolve() == target:
            return
        shutil.rmtree(target, ignore_errors=True)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(folder, target)

    def read_frame(self, video_id: int, t: int, ext: str) -> bytes:
        return self.frame_path(video_id, t, ext).read_bytes()

    # --- flow -------------------------------------------------------------------------------

    def flow_location(self, video_id: int) -> Path:
        return self.video_dir(video_id) / "flow.zarr"

    def remove_flow(self, video_id: int) -> None:
        shutil.rmtree(self.flow_location(video_id), ignore_errors=True)

    # --- exports ----------------------------------------------------------------------------

    @contextmanager
    def writing_export(self, export_id: int) -> Iterator[Path]:
        folder = self.export_dir(export_id)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        yield folder

    def export_file(self, export_id: int, filename: str) -> StoredFile | None:
        path = self.export_dir(export_id) / safe_name(filename)
        if not path.is_file():
            return None
        return StoredFile(path.stat().st_size, path, lambda: _chunks(path))

    def remove_export(self, export_id: int) -> None:
        shutil.rmtree(self.export_dir(export_id), ignore_errors=True)

    # --- imports ----------------------------------------------------------------------------

    def store_import(self, import_id: int, upload: Path, name: str) -> None:
        folder = self.import_dir(import_id)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        os.replace(upload, folder / safe_name(name))

    @contextmanager
    def fetch_import(self, import_id: int) -> Iterator[Path]:
        yield self.import_dir(import_id)

    def remove_import(self, import_id: int) -> None:
        shutil.rmtree(self.import_dir(import_id), ignore_errors=True)


def _chunks(path: Path) -> Iterator[bytes]:
    with path.open("rb") as file:
        while chunk := file.read(CHUNK):
            yield chunk
