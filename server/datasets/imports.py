"""Importing a TAP-Vid dataset into a project: staging the upload and reading it into ready
videos and imported tracks.

Every video of the dataset becomes a ready video whose frames are stored as PNG (lossless,
so an export at native resolution gives back the same pixels; a kinetics video's frames are
the decoded JPEGs, which a kinetics export encodes again), and every track becomes a track
with ``interpolation="imported"``: one keyframe per visible frame (``ENTER`` and ``EXIT`` at
the ends of each visible segment, ``MOVE`` between), so its dense track is exactly the
dataset's points and the assist never re-interpolates it. Visible points within the format's
tolerance outside the image are moved onto its border. Videos and tracks carry
``provenance`` (import id, format, source file, the name and track index in the source).
An import is all or nothing: frames are staged in the import's folder and every row is
written in one transaction at the end. Pickles are loaded by the restricted unpickler of
``model.tapvid.safe_pickle``, which runs no code from the file. The request side (storing
the upload, queueing the job) is ``server.services.imports``.
"""

from __future__ import annotations

import shutil
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import cv2
import numpy as np
from sqlalchemy import update

from assist.keyframes import Keyframe, KeyframeError, parse_keyframes
from assist.track import dense_track
from model.tapvid import TapVidFormatError
from model.tapvid.formats import SHARD_PATTERN, Format, kinetics_shards, load_pickle, read_dataset
from server.config import Settings
from server.db.engine import Database
from server.db.models import Import, Track, TrackRevision, Video
from server.ingest import IngestError, Limits
from server.jobs.outbox import enqueue
from server.media import MediaStore

ZIP_EXPANSION_LIMIT = 8  # a zip of shards may unpack to this many times the upload limit


class DatasetError(ValueError):
    """A dataset that cannot be imported; ``message`` says why, for a person."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


def imported_keyframes(points_px: np.ndarray, occluded: np.ndarray) -> list[Keyframe]:
    """One keyframe per visible frame of one track (``points_px`` ``[T, 2]``, ``occluded``
    ``[T]``): ``ENTER`` and ``EXIT`` at the ends of each visible segment, ``MOVE`` between."""
    edges = np.diff(np.concatenate([[0], (~occluded).astype(np.int8), [0]]))
    keyframes = []
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        end = int(stop) - 1
        for t in range(int(start), end + 1):
            kind = "ENTER" if t == start else "EXIT" if t == end else "MOVE"
            keyframes.append(Keyframe(t, float(points_px[t, 0]), float(points_px[t, 1]), kind))
        if start == end:
            keyframes.append(Keyframe(end, keyframes[-1].x, keyframes[-1].y, "EXIT"))
    return keyframes


def imported_track_fields(
    points: np.ndarray, occluded: np.ndarray, width: int, height: int
) -> dict[str, Any]:
    """The stored fields of an imported track from normalised ``points`` ``[T, 2]``."""
    points_px = np.clip(points.astype(np.float64), 0.0, 1.0) * (width, height)
    try:
        keyframes = parse_keyframes(
            imported_keyframes(points_px, occluded), len(occluded), width, height
        )
    except KeyframeError as exc:  # cannot happen for points on the image: a bug if it does
        raise RuntimeError(f"imported keyframes are invalid: {exc}") from exc
    dense = dense_track(keyframes, len(occluded), "imported")
    visible = ~occluded
    if not (
        np.array_equal(dense.occluded, occluded)
        and np.array_equal(dense.points[visible], points_px[visible])
    ):
        raise RuntimeError("the imported keyframes do not reproduce the dataset's points")
    return {
        "keyframes": [kf.as_dict() for kf in keyframes],
        "points": dense.points_json(),
        "occluded": [bool(o) for o in dense.occluded],
        "method": dense.method,
        "note": dense.note,
    }


@dataclass(frozen=True)
class _Staged:
    """A validated video whose frames are written to ``frames`` (a staging folder)."""

    name: str
    frames: Path
    width: int
    height: int
    points: np.ndarray  # float32 [N, T, 2], normalised
    occluded: np.ndarray  # bool [N, T]


def _source(folder: Path, fmt: Format, max_bytes: int) -> Path:
    """The dataset in an import's folder: ``source.pkl``, or for kinetics the ``shards``
    folder (unpacked from ``source.zip`` when that is what was uploaded)."""
    if fmt != "tapvid-kinetics":
        return folder / "source.pkl"
    shards = folder / "shards"
    if (folder / "source.zip").exists():
        shutil.rmtree(shards, ignore_errors=True)
        _unzip_shards(folder / "source.zip", shards, max_bytes)
    return shards


def _unzip_shards(archive: Path, shards: Path, max_bytes: int) -> None:
    """Unpack the shard files of a zip (at its top level or all in one folder of it)."""
    try:
        with zipfile.ZipFile(archive) as source:
            members = [
                info
                for info in source.infolist()
                if not info.is_dir() and SHARD_PATTERN.match(PurePosixPath(info.filename).name)
            ]
            if not members:
                raise DatasetError("the zip holds no shard files named like 0000_of_0010.pkl")
            folders = sorted({str(PurePosixPath(info.filename).parent) for info in members})
            if len(folders) > 1:
                raise DatasetError(f"the zip has shard files in several folders: {folders}")
            if sum(info.file_size for info in members) > ZIP_EXPANSION_LIMIT * max_bytes:
                raise DatasetError("the zip unpacks to more than the upload limit allows")
            shards.mkdir(parents=True)
            for info in members:
                target = shards / PurePosixPath(info.filename).name  # no path from the zip
                with source.open(info) as data, target.open("wb") as out:
                    shutil.copyfileobj(data, out, 1 << 20)
    except (zipfile.BadZipFile, EOFError) as exc:
        raise DatasetError(f"the zip is damaged: {exc}") from exc


def _count_kinetics_videos(shards: Path) -> int:
    """How many videos a kinetics folder holds, for progress (the reader checks the rest).

    Unpickling JPEG bytes costs little next to decoding them and writing PNGs."""
    return sum(
        len(data)
        for shard in kinetics_shards(shards)
        if isinstance(data := load_pickle(shard), list)
    )


def _stage(
    source: Path,
    fmt: Format,
    staging: Path,
    settings: Settings,
    on_progress: Callable[[float], None],
) -> list[_Staged]:
    """Read and validate every video, writing its frames as PNG under ``staging``, within
    the ingest limits: frames per video, pixels per frame, and RGB bytes for the whole
    import (a pickle may name one array many times: small to upload, huge to store), and at
    most ``max_import_videos`` videos."""
    limits, max_frames = Limits.from_settings(settings), settings.max_frames
    decoded = 0
    if fmt == "tapvid-kinetics":
        videos: Any = read_dataset(source, fmt)
        total = _count_kinetics_videos(source)
    else:  # one pickle, loaded whole by the reader anyway: validate everything first
        videos = list(read_dataset(source, fmt))
        total = len(videos)
    if total > settings.max_import_videos:
        raise DatasetError(
            f"the dataset has {total} videos; an import takes at most "
            f"{settings.max_import_videos} (TAPVID_MAX_IMPORT_VIDEOS)"
        )
    staged = []
    for k, (name, frames, points, occluded) in enumerate(videos):
        if not 1 <= len(name) <= 255:
            raise DatasetError(f"video {k}: a video name must have 1 to 255 characters")
        if len(frames) > max_frames:
            raise DatasetError(f"video {name!r} has {len(frames)} frames; at most {max_frames}")
        try:
            limits.check_frame(frames.shape[2], frames.shape[1], f"video {name!r}")
        except IngestError as exc:
            raise DatasetError(exc.message) from exc
        decoded += frames.size
        if decoded > limits.max_decoded:
            raise DatasetError(
                f"the videos up to {name!r} already hold {decoded / 2**30:.1f} GiB of frames, "
                f"more than an import may store ({limits.max_decoded / 2**30:g} GiB, "
                "TAPVID_MAX_DECODED_GIB)"
            )
        folder = staging / str(k)
        folder.mkdir(parents=True)
        for t, frame in enumerate(frames):
            if not cv2.imwrite(
                str(folder / f"{t:06d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
            ):
                raise OSError(f"could not write frame {t} of video {name!r}")
        height, width = frames.shape[1:3]
        staged.append(_Staged(name, folder, int(width), int(height), points, occluded))
        on_progress(0.9 * (k + 1) / max(total, 1))
    return staged


def _store(
    db: Database, media: MediaStore, row: Import, staged: list[_Staged], fps: float
) -> dict[str, Any]:
    """Create the videos and tracks of ``staged`` in one transaction; move their frames in
    (with media on S3: upload them, in the transaction, as a video's source is)."""
    base = {"import_id": row.id, "format": row.format, "source": row.filename}
    moved: list[int] = []
    try:
        with db.write() as session:
            video_ids, n_tracks = [], 0
            for item in staged:
                n, n_frames = item.occluded.shape
                video = Video(
                    project_id=row.project_id,
                    name=item.name,
                    source_kind="tapvid",
                    status="ready",
                    progress=1.0,
                    n_frames=n_frames,
                    width=item.width,
                    height=item.height,
                    fps=fps,
                    source_width=item.width,
                    source_height=item.height,
                    frame_ext="png",
                    provenance={**base, "video": item.name},
                    created_by=row.created_by,
                )
                session.add(video)
                session.flush()
                media.remove_video(video.id)  # nothing stale from an id used before
                moved.append(video.id)
                media.store_frames(video.id, item.frames)
                enqueue(session, "flow", {"video_id": video.id})
                new_tracks = [
                    Track(
                        video_id=video.id,
                        revision=1,
                        interpolation="imported",
                        state=row.track_state,
                        provenance={**base, "video": item.name, "track": i},
                        created_by=row.created_by,
                        updated_by=row.created_by,
                        **imported_track_fields(
                            item.points[i], item.occluded[i], item.width, item.height
                        ),
                    )
                    for i in range(n)
                ]
                session.add_all(new_tracks)
                session.flush()
                session.add_all(
                    TrackRevision(
                        track_id=track.id,
                        revision=1,
                        keyframes=track.keyframes,
                        tag=track.tag,
                        interpolation="imported",
                        author_id=row.created_by,
                    )
                    for track in new_tracks
                )
                session.flush()
                video_ids.append(video.id)
                n_tracks += n
            summary = {"videos": video_ids, "tracks": n_tracks}
            session.execute(update(Import).where(Import.id == row.id).values(summary=summary))
            session.commit()
    except BaseException:
        for video_id in moved:
            media.remove_video(video_id)
        raise
    return summary


def import_dataset(
    db: Database,
    media: MediaStore,
    settings: Settings,
    *,
    import_id: int,
    on_progress: Callable[[float], None] = lambda _: None,
) -> dict[str, Any]:
    """Import the dataset stored for import ``import_id``; returns ``{videos, tracks}``.

    Raises ``DatasetError`` (naming the uploaded file, the video and the problem) for a
    dataset that breaks the format; then nothing is stored.
    """
    with db.read() as session:
        row = session.get(Import, import_id)
        if row is None:
            raise RuntimeError(f"import {import_id} no longer exists")
    if row.summary is not None:  # stored already, by a run that a crash interrupted later
        return row.summary
    fmt: Format = row.format  # type: ignore[assignment]
    with media.fetch_import(import_id) as folder:  # with media on S3: a downloaded copy
        staging = folder / "staging"
        shutil.rmtree(staging, ignore_errors=True)
        try:
            source = _source(folder, fmt, settings.max_upload_mb * 2**20)
            staged = _stage(source, fmt, staging, settings, on_progress)
            summary = _store(db, media, row, staged, settings.image_fps)
        except TapVidFormatError as exc:  # name the upload, not the path in the media store
            message = str(exc)
            for path in (folder / "source.pkl", folder / "shards"):
                message = message.replace(str(path), row.filename)
            raise DatasetError(message) from exc
        except DatasetError as exc:
            raise DatasetError(f"{row.filename}: {exc.message}") from exc
    media.remove_import(import_id)  # the frames are stored; the pickle goes
    return summary
