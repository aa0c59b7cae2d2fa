"""The media store: frames and optical flow of each video under one storage root.

Every path is built here and checked to stay inside the root, so no user-given name can
reach outside it. Layout::

    uploads/<random>.<ext>          an upload being received or checked
    videos/<id>/source.<ext>        the uploaded file, kept for provenance
    videos/<id>/frames/000000.jpg   decoded frames, by decode-order index (``.png`` for
                                    imported videos, whose frames are kept losslessly)
    videos/<id>/frames.partial/     frames of an ingest in progress (removed on failure)
    videos/<id>/flow.zarr/          forward and backward flow (``opticalflow.store``)
    exports/<id>/                   a TAP-Vid export (a pickle, or a zip of shards)
    imports/<id>/                   an uploaded TAP-Vid dataset and its frames being imported
"""

from __future__ import annotations

import shutil
import uuid
from pathlib import Path

FRAME_MEDIA_TYPES = {"jpg": "image/jpeg", "png": "image/png"}  # frame file suffix -> type


class MediaStore:
    def __init__(self, root: Path) -> None:
        self.root = root.resolve()
        (self.root / "uploads").mkdir(parents=True, exist_ok=True)
        (self.root / "videos").mkdir(parents=True, exist_ok=True)

    def _inside(self, path: Path) -> Path:
        resolved = path.resolve()
        if not resolved.is_relative_to(self.root):
            raise ValueError(f"path {path} is outside the storage root")
        return resolved

    def new_upload_path(self, suffix: str) -> Path:
        safe = "".join(c for c in suffix.lower() if c.isalnum() or c == ".")[:10]
        return self._inside(self.root / "uploads" / f"{uuid.uuid4().hex}{safe}")

    def video_dir(self, video_id: int) -> Path:
        return self._inside(self.root / "videos" / str(int(video_id)))

    def frames_dir(self, video_id: int) -> Path:
        return self.video_dir(video_id) / "frames"

    def partial_frames_dir(self, video_id: int) -> Path:
        return self.video_dir(video_id) / "frames.partial"

    def frame_path(self, video_id: int, t: int, ext: str = "jpg") -> Path:
        """Frame ``t`` of a video; ``ext`` is the video's ``frame_ext`` (``jpg`` or ``png``)."""
        if ext not in FRAME_MEDIA_TYPES:
            raise ValueError(f"unknown frame type {ext!r}")
        return self.frames_dir(video_id) / f"{int(t):06d}.{ext}"

    def flow_path(self, video_id: int) -> Path:
        """The video's flow store (complete only once its ``flow`` job has finished)."""
        return self.video_dir(video_id) / "flow.zarr"

    def source_path(self, video_id: int) -> Path | None:
        found = sorted(self.video_dir(video_id).glob("source*"))
        return found[0] if found else None

    def export_dir(self, export_id: int) -> Path:
        return self._inside(self.root / "exports" / str(int(export_id)))

    def import_dir(self, import_id: int) -> Path:
        return self._inside(self.root / "imports" / str(int(import_id)))

    def remove_video(self, video_id: int) -> None:
        shutil.rmtree(self.video_dir(video_id), ignore_errors=True)

    def remove_frames(self, video_id: int) -> None:
        shutil.rmtree(self.frames_dir(video_id), ignore_errors=True)
        shutil.rmtree(self.partial_frames_dir(video_id), ignore_errors=True)
