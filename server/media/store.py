"""The media store's interface, ``MediaStore``, which every caller uses: the backends are
``server.media.local`` (a folder) and ``server.media.s3`` (object storage).

Jobs read and write media through it without knowing where they are. Where a step needs
files on this machine (a decoder reads a file; an export is written as one), the store hands
out a local folder, ``writing_*`` for what a job produces and ``fetch_*`` for what it
consumes: for the folder backend it is the media folder itself, for S3 a working folder in
the scratch that is uploaded when the block ends without error and removed in any case.
Names are checked here (``safe_name``) and ids are ints, so no user-given name reaches
outside the store.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import tempfile
import time
import uuid
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from zarr.abc.store import Store

FRAME_MEDIA_TYPES = {"jpg": "image/jpeg", "png": "image/png"}  # frame file suffix -> type
Progress = Callable[[float], None]
_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,254}")
STALE_UPLOAD_SECONDS = 24 * 3600
"""A file under ``scratch/uploads`` untouched this long was left by a killed process: one
being received is written to all the while, and one received is consumed within seconds."""
UNLOCKED_GRACE_SECONDS = 60
"""A working folder is only swept this long after it was last changed, so that one whose
process has created it but not yet taken its lock is left alone."""


def _entries(folder: Path) -> list[Path]:
    """What ``folder`` holds now (nothing if it does not exist)."""
    try:
        return [folder / name for name in os.listdir(folder)]
    except FileNotFoundError:
        return []


def _age(path: Path) -> float:
    """Seconds since ``path`` last changed (0 if it is gone meanwhile)."""
    try:
        return time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return 0.0


def safe_name(name: str) -> str:
    """``name`` when it is one plain file name (letters, digits, ``._-``, not starting with a
    dot), else ValueError: it never names another folder."""
    if not _SAFE_NAME.fullmatch(name):
        raise ValueError(f"{name!r} is not a plain file name")
    return name


def frame_name(t: int, ext: str) -> str:
    """The file name of frame ``t``; ``ext`` is the video's ``frame_ext`` (jpg or png)."""
    if ext not in FRAME_MEDIA_TYPES:
        raise ValueError(f"unknown frame type {ext!r}")
    return f"{int(t):06d}.{ext}"


def decode_frame(data: bytes, what: str) -> np.ndarray:
    """A stored frame's file as RGB ``[H, W, 3]`` uint8 (``what`` names it in the error)."""
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"{what} in the media store is unreadable")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


@dataclass(frozen=True)
class StoredFile:
    """A stored file to send: its ``size``, its ``path`` where it is a file on this machine
    (else None), and ``chunks()``, its bytes in pieces."""

    size: int
    path: Path | None
    chunks: Callable[[], Iterator[bytes]]


class MediaStore(ABC):
    """Where a deployment's media live (the layout is in ``server.media``'s docstring).

    ``scratch`` is this machine's own folder: ``uploads/`` for files being received, and,
    for a backend that is not a local folder, ``work/`` for the jobs' working folders.
    Reads of what is not stored raise ``FileNotFoundError``.
    """

    def __init__(self, scratch: Path) -> None:
        self.scratch = scratch.resolve()
        (self.scratch / "uploads").mkdir(parents=True, exist_ok=True)

    def new_upload_path(self, suffix: str) -> Path:
        """A new file name under ``uploads/`` on this machine, for a file being received."""
        safe = "".join(c for c in suffix.lower() if c.isalnum() or c == ".")[:10]
        return self.scratch / "uploads" / f"{uuid.uuid4().hex}{safe}"

    @contextmanager
    def _working_folder(self, name: str) -> Iterator[Path]:
        """A new, empty folder under ``scratch/work/`` for one step, removed at the end.
        The process holds an exclusive lock on ``<folder>.lock`` beside it meanwhile, so
        that what a killed process left can be told from what a live one uses
        (:meth:`sweep_scratch`)."""
        work = self.scratch / "work"
        work.mkdir(exist_ok=True)
        folder = Path(tempfile.mkdtemp(prefix=f"{safe_name(name)}-", dir=work))
        lock = folder.with_name(folder.name + ".lock")
        try:
            with lock.open("w") as held:
                fcntl.flock(held, fcntl.LOCK_EX)
                try:
                    yield folder
                finally:
                    shutil.rmtree(folder, ignore_errors=True)
        finally:
            lock.unlink(missing_ok=True)

    def sweep_scratch(self) -> int:
        """Remove what killed processes left in this machine's scratch: working folders whose
        lock no process holds, and uploads untouched for :data:`STALE_UPLOAD_SECONDS`.
        Safe while other processes of the data folder run (each process calls it as it
        opens its storage); returns how many entries it removed."""
        removed = 0
        for upload in _entries(self.scratch / "uploads"):
            if upload.is_file() and _age(upload) > STALE_UPLOAD_SECONDS:
                upload.unlink(missing_ok=True)
                removed += 1
        for entry in _entries(self.scratch / "work"):
            folder = entry.with_suffix("") if entry.suffix == ".lock" else entry
            if not entry.exists():
                continue  # removed with its folder earlier in this sweep
            if entry == folder and _age(folder) < UNLOCKED_GRACE_SECONDS:
                continue
            if entry != folder and folder.exists():
                continue  # a lock whose folder is there: judged with the folder
            lock = folder.with_name(folder.name + ".lock")
            with lock.open("a") as probe:
                try:
                    fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    continue  # a live process works in it
                shutil.rmtree(folder, ignore_errors=True)
                lock.unlink(missing_ok=True)
            removed += 1
        return removed

    @abstractmethod
    def check(self) -> None:
        """Raise ValueError, saying what is wrong, when the store cannot be used."""

    # --- videos -------------------------------------------------------------------------

    @abstractmethod
    def store_source(self, video_id: int, upload: Path, suffix: str) -> None:
        """Make ``upload`` (a local file, consumed) the video's ``source<suffix>``, first
        removing whatever a video of the same id left (a crash after deleting it)."""

    @abstractmethod
    def fetch_source(self, video_id: int) -> AbstractContextManager[Path]:
        """The video's source as a local file, for the block; FileNotFoundError if none."""

    @abstractmethod
    def remove_video(self, video_id: int) -> None:
        """Delete everything of the video: source, frames and flow."""

    # --- frames -------------------------------------------------------------------------

    @abstractmethod
    def writing_frames(
        self, video_id: int, on_progress: Progress | None = None
    ) -> AbstractContextManager[Path]:
        """A local folder (not yet existing) for an ingest to decode the video's frames
        into; they are the video's frames once the block ends without error (S3: uploaded
        then, ``on_progress`` seeing the fraction done)."""

    @abstractmethod
    def store_frames(
        self, video_id: int, folder: Path, on_progress: Progress | None = None
    ) -> None:
        """Make the frame files in the local ``folder`` (consumed) the video's frames."""

    @abstractmethod
    def read_frame(self, video_id: int, t: int, ext: str) -> bytes:
        """The stored file of frame ``t`` (JPEG, or PNG where ``ext`` is ``png``)."""

    def read_frames(self, video_id: int, n_frames: int, ext: str) -> Iterator[bytes]:
        """Frames ``0 .. n_frames - 1`` in order (a backend may read ahead)."""
        for t in range(n_frames):
            yield self.read_frame(video_id, t, ext)

    # --- flow ---------------------------------------------------------------------------

    @abstractmethod
    def flow_location(self, video_id: int) -> Path | Store:
        """Where the video's flow store is, for ``opticalflow.store.FlowStore.create`` and
        ``open`` (complete only once its ``flow`` job has finished)."""

    @abstractmethod
    def remove_flow(self, video_id: int) -> None: ...

    # --- exports ------------------------------------------------------------------------

    @abstractmethod
    def writing_export(self, export_id: int) -> AbstractContextManager[Path]:
        """An empty local folder for an export job's files; what it holds when the block ends
        without error is the export's stored files (replacing an earlier attempt's)."""

    @abstractmethod
    def export_file(self, export_id: int, filename: str) -> StoredFile | None:
        """The export's stored file, or None when it is not (or no longer) stored."""

    @abstractmethod
    def remove_export(self, export_id: int) -> None: ...

    # --- imports ------------------------------------------------------------------------

    @abstractmethod
    def store_import(self, import_id: int, upload: Path, name: str) -> None:
        """Store ``upload`` (a local file, or a folder of files; consumed) as ``name`` in the
        import's folder, replacing whatever was there."""

    @abstractmethod
    def fetch_import(self, import_id: int) -> AbstractContextManager[Path]:
        """The import's stored files in a local folder, for the block, in which the job may
        also write its own (staged frames)."""

    @abstractmethod
    def remove_import(self, import_id: int) -> None: ...
