"""Receiving an uploaded file into the media store's uploads folder, within the size limit."""

from __future__ import annotations

from pathlib import Path

from fastapi import UploadFile

from server.errors import PayloadTooLarge
from server.media import MediaStore

CHUNK = 1 << 20


def receive_upload(file: UploadFile, *, media: MediaStore, suffix: str, limit_mb: int) -> Path:
    """Copy ``file`` to a new path under ``uploads/``; 413 (and nothing kept) past the limit."""
    limit = limit_mb * 2**20
    target = media.new_upload_path(suffix)
    received = 0
    try:
        with target.open("wb") as out:
            while chunk := file.file.read(CHUNK):
                received += len(chunk)
                if received > limit:
                    raise PayloadTooLarge(f"upload is larger than the limit of {limit_mb} MiB")
                out.write(chunk)
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    return target
