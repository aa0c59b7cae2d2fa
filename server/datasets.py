"""TAP-Vid datasets in and out of a project: export, import and statistics.

The bridge between a project's storage (tracks in the database, frames in the media store)
and ``model.tapvid`` (the pickle formats, their streaming writers and validating reader, the
dataset statistics). The export and import jobs, the CLI and the statistics endpoint call
these functions; the rules below are the documented behaviour of all of them. The export job
also keeps the media store bounded: only the newest ``exports_keep`` finished exports of a
project keep their files (``prune_exports``).

Which tracks: ``"accepted"`` (the default) takes the tracks in state ``accepted``, ``"all"``
every track whatever its state. A video without such a track, or not ready, is left out of
exports and statistics and listed under ``skipped`` with the reason; when nothing is left
the export is an empty (valid) dataset and its ``note`` says why.

Export: videos in id order, tracks in id order, each track's stored dense ``points`` and
``occluded`` (pixels become normalised ``(x / W, y / H)``; points on occluded frames are
filled by the writers' rule: the nearest visible frame's position, ``(0, 0)`` for a track
never visible). A video's name is its name in the dataset; a name that several exported
videos share gets `` (video <id>)`` appended, so names stay unique. Memory is bounded by one
video: frames are read from the media store a video at a time and the writers stream.
``tapvid-kinetics`` shards are zipped (into ``<stem>/0000_of_0010.pkl`` ...) for download.

Import: every video of the dataset becomes a ready video whose frames are stored as PNG
(lossless, so an export at native resolution gives back the same pixels; a kinetics video's
frames are the decoded JPEGs, which a kinetics export encodes again), and every track
becomes a track with ``interpolation="imported"``: one keyframe per visible frame (``ENTER``
and ``EXIT`` at the ends of each visible segment, ``MOVE`` between), so its dense track is
exactly the dataset's points and the assist never re-interpolates it. Visible points within
the format's tolerance outside the image are moved onto its border. Videos and tracks carry
``provenance`` (import id, format, source file, the name and track index in the source).
An import is all or nothing: frames are staged in the import's folder and every row is
written in one transaction at the end. Pickles are loaded by the restricted unpickler of
``model.tapvid.safe_pickle``, which runs no code from the file.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Literal

import cv2
import numpy as np
from sqlalchemy import select, update
from sqlalchemy.orm import Session

from assist.keyframes import Keyframe, KeyframeError, parse_keyframes
from assist.track import dense_track
from model.tapvid import WRITERS, DatasetStats, KineticsWriter, TapVidFormatError, video_stats
from model.tapvid.formats import SHARD_PATTERN, Format, kinetics_shards, load_pickle, read_dataset
from model.tapvid.writers import Resolution
from server.config import Settings
from server.db.engine import Database
from server.db.models import (
    DoubleTrack,
    Export,
    Import,
    Job,
    Track,
    TrackRevision,
    Video,
    utcnow,
)
from server.ingest import IngestError, Limits
from server.jobs.context import JobContext
from server.jobs.outbox import enqueue
from server.media import MediaStore

TrackSelection = Literal["accepted", "all"]
FrameProgress = Callable[[int, int], None]  # (frames done, frames in all)
ZIP_EXPANSION_LIMIT = 8  # a zip of shards may unpack to this many times the upload limit


class DatasetError(ValueError):
    """A dataset that cannot be imported; ``message`` says why, for a person."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


@dataclass(frozen=True)
class SelectedVideo:
    """A video to export: ``name`` is unique in the dataset, ``n_tracks`` its chosen tracks."""

    id: int
    name: str
    n_frames: int
    width: int
    height: int
    frame_ext: str
    n_tracks: int


def _chosen(tracks: TrackSelection) -> list[Any]:
    """Which tracks a dataset holds: accepted ones (or all) that are not deleted, never an
    independent second annotation (``services.double``: it repeats the first round's points,
    for agreement). Of these, a track occluded on every frame is left out too (``_visible``)."""
    second = Track.id.not_in(select(DoubleTrack.second_track_id))
    live = [second, Track.deleted_at.is_(None)]
    return [*live, Track.state == "accepted"] if tracks == "accepted" else live


def _visible(occluded: list[bool]) -> bool:
    return not all(occluded)


def select_videos(
    session: Session, *, project_id: int, tracks: TrackSelection, video_ids: list[int] | None
) -> tuple[list[SelectedVideo], list[dict[str, Any]]]:
    """The project's videos (all, or ``video_ids``) to export, and those skipped with why."""
    videos = session.scalars(
        select(Video).where(Video.project_id == project_id).order_by(Video.id)
    ).all()
    gone: list[dict[str, Any]] = []
    if video_ids is not None:
        wanted = set(video_ids)
        videos = [v for v in videos if v.id in wanted]
        found = {v.id for v in videos}  # an export's videos may be deleted before it runs
        gone = [{"video_id": i, "name": None, "reason": "deleted"} for i in sorted(wanted - found)]
    counts = Counter(
        video_id
        for video_id, occluded in session.execute(
            select(Track.video_id, Track.occluded)
            .join(Video, Track.video_id == Video.id)
            .where(Video.project_id == project_id, *_chosen(tracks))
        )
        if _visible(occluded)
    )
    chosen, skipped = [], gone
    for video in videos:
        if video.status != "ready":
            skipped.append(_skip(video, f"not ready ({video.status})"))
        elif not counts.get(video.id):
            skipped.append(_skip(video, "no tracks" if tracks == "all" else "no accepted tracks"))
        else:
            chosen.append(video)
    names = Counter(v.name for v in chosen)
    return [
        SelectedVideo(
            id=v.id,
            name=v.name if names[v.name] == 1 else f"{v.name} (video {v.id})",
            n_frames=v.n_frames,
            width=v.width,
            height=v.height,
            frame_ext=v.frame_ext,
            n_tracks=counts[v.id],
        )
        for v in chosen
    ], skipped


def _skip(video: Video, reason: str) -> dict[str, Any]:
    return {"video_id": video.id, "name": video.name, "reason": reason}


def _empty_note(tracks: TrackSelection) -> str:
    if tracks == "accepted":
        return (
            'no video has accepted tracks, so the dataset is empty; tracks "all" '
            "(--tracks all) takes the tracks in every state"
        )
    return "no video has tracks, so the dataset is empty"


def load_tracks(
    session: Session, video: SelectedVideo, tracks: TrackSelection
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """``(track ids, points [N, T, 2] in pixels with NaN where occluded, occluded [N, T])``."""
    rows = [
        row
        for row in session.execute(
            select(Track.id, Track.points, Track.occluded)
            .where(Track.video_id == video.id, *_chosen(tracks))
            .order_by(Track.id)
        )
        if _visible(row.occluded)
    ]
    points = np.full((len(rows), video.n_frames, 2), np.nan)
    occluded = np.ones((len(rows), video.n_frames), dtype=bool)
    for n, (track_id, track_points, track_occluded) in enumerate(rows):
        if len(track_points) != video.n_frames or len(track_occluded) != video.n_frames:
            raise RuntimeError(
                f"track {track_id} has {len(track_points)} points for the {video.n_frames} "
                f"frames of video {video.id}"
            )
        occluded[n] = track_occluded
        for t, point in enumerate(track_points):
            if point is not None and not track_occluded[t]:
                points[n, t] = point
    return [row[0] for row in rows], points, occluded


def read_frames(
    media: MediaStore, video: SelectedVideo, on_frame: Callable[[], None]
) -> Iterator[np.ndarray]:
    """The stored frames of ``video`` as RGB uint8 ``[H, W, 3]``, one at a time."""
    for t in range(video.n_frames):
        path = media.frame_path(video.id, t, video.frame_ext)
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise FileNotFoundError(f"video {video.id}: frame {t} is missing from the media store")
        yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        on_frame()


def write_export(
    db: Database,
    media: MediaStore,
    *,
    project_id: int,
    fmt: Format,
    resolution: Resolution,
    tracks: TrackSelection,
    video_ids: list[int] | None,
    shards: int,
    output: Path,
    on_progress: FrameProgress = lambda done, total: None,
) -> dict[str, Any]:
    """Write the dataset to ``output`` (a pickle, or a folder of shards for kinetics).

    Returns the summary: ``videos``, ``tracks`` and ``frames`` written, ``skipped`` videos
    and a ``note`` when the dataset is empty.
    """
    with db.read() as session:
        chosen, skipped = select_videos(
            session, project_id=project_id, tracks=tracks, video_ids=video_ids
        )
    total = sum(v.n_frames for v in chosen)
    done = 0

    def frame_done() -> None:
        nonlocal done
        done += 1
        on_progress(done, total)

    writer = KineticsWriter(output, shards) if fmt == "tapvid-kinetics" else WRITERS[fmt](output)
    n_tracks = 0
    with writer:
        for video in chosen:
            with db.read() as session:
                _, points, occluded = load_tracks(session, video, tracks)
            frames = read_frames(media, video, frame_done)
            writer.add(video.name, frames, points, occluded, video.width, video.height, resolution)
            n_tracks += len(points)
    return {
        "videos": len(chosen),
        "tracks": n_tracks,
        "frames": total,
        "skipped": skipped,
        "note": None if chosen else _empty_note(tracks),
    }


def zip_shards(folder: Path, archive: Path) -> None:
    """Zip the shard files of ``folder`` as ``<archive stem>/<shard>`` (stored, not deflated:
    pickled JPEGs do not compress)."""
    partial = archive.with_name(archive.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_STORED, allowZip64=True) as out:
        for shard in sorted(folder.iterdir()):
            out.write(shard, f"{archive.stem}/{shard.name}")
    os.replace(partial, archive)


def run_export(context: JobContext, payload: dict[str, Any]) -> None:
    """The ``export`` job: write the export's file under ``exports/<id>/`` and its summary."""
    export_id = int(payload["export_id"])
    with context.db.read() as session:
        export = session.get(Export, export_id)
        if export is None:
            raise RuntimeError(f"export {export_id} no longer exists")
    folder = context.media.export_dir(export_id)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    target = folder / export.filename
    kinetics = export.format == "tapvid-kinetics"
    summary = write_export(
        context.db,
        context.media,
        project_id=export.project_id,
        fmt=export.format,  # type: ignore[arg-type]
        resolution=256 if export.resolution == "256" else "native",
        tracks=export.tracks,  # type: ignore[arg-type]
        video_ids=export.video_ids,
        shards=export.shards,
        output=folder / "shards" if kinetics else target,
        on_progress=lambda done, total: context.progress(0.99 * done / total),
    )
    if kinetics:
        zip_shards(folder / "shards", target)
        shutil.rmtree(folder / "shards")
    summary["bytes"] = target.stat().st_size
    with context.db.write() as session:
        session.execute(update(Export).where(Export.id == export_id).values(summary=summary))
        session.commit()
        prune_exports(
            session,
            media=context.media,
            project_id=export.project_id,
            keep=context.settings.exports_keep,
            finished=export_id,
        )


def prune_exports(
    session: Session, *, media: MediaStore, project_id: int, keep: int, finished: int
) -> list[int]:
    """Delete the files of the project's finished exports but the newest ``keep`` (by id;
    0 keeps all), counting export ``finished``, whose job is about to be marked done. The
    rows stay, with ``removed_at`` set, so the list says what went. Returns the pruned ids."""
    if keep <= 0:
        return []
    stored = session.scalars(
        select(Export)
        .join(Job, Export.job_id == Job.id)
        .where(
            Export.project_id == project_id,
            Export.removed_at.is_(None),
            (Job.status == "done") | (Export.id == finished),
        )
        .order_by(Export.id.desc())
    ).all()
    pruned = stored[keep:]
    for export in pruned:
        export.removed_at = utcnow()
    session.commit()
    for export in pruned:
        shutil.rmtree(media.export_dir(export.id), ignore_errors=True)
    return [export.id for export in pruned]


def fail_export(context: JobContext, payload: dict[str, Any], error: str) -> None:
    shutil.rmtree(context.media.export_dir(int(payload["export_id"])), ignore_errors=True)


# --- import ---------------------------------------------------------------------------------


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
    """Create the videos and tracks of ``staged`` in one transaction; move their frames in."""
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
                media.video_dir(video.id).mkdir(parents=True)
                os.replace(item.frames, media.frames_dir(video.id))
                moved.append(video.id)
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
    folder = media.import_dir(import_id)
    staging = folder / "staging"
    shutil.rmtree(staging, ignore_errors=True)
    fmt: Format = row.format  # type: ignore[assignment]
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
    shutil.rmtree(folder, ignore_errors=True)  # the frames are stored; the pickle goes
    return summary


def run_import(context: JobContext, payload: dict[str, Any]) -> None:
    """The ``import`` job."""
    import_dataset(
        context.db,
        context.media,
        context.settings,
        import_id=int(payload["import_id"]),
        on_progress=context.progress,
    )


def fail_import(context: JobContext, payload: dict[str, Any], error: str) -> None:
    shutil.rmtree(context.media.import_dir(int(payload["import_id"])), ignore_errors=True)


# --- statistics -----------------------------------------------------------------------------


def _distribution(values: np.ndarray) -> dict[str, Any]:
    values = np.asarray(values, dtype=np.float64)
    values = values[~np.isnan(values)]
    if not values.size:
        return {"count": 0, "mean": None, "median": None, "min": None, "max": None}
    return {
        "count": int(values.size),
        "mean": float(values.mean()),
        "median": float(np.median(values)),
        "min": float(values.min()),
        "max": float(values.max()),
    }


def project_stats(
    session: Session, *, project_id: int, tracks: TrackSelection
) -> tuple[dict[str, Any], DatasetStats]:
    """The statistics of the tracks export would write (JSON-ready), and for ``plot_stats``.

    Diameters are fractions of the image (``model.tapvid.stats``); clusters use the paper's
    agglomerative method at the 256x256 scale.
    """
    chosen, skipped = select_videos(session, project_id=project_id, tracks=tracks, video_ids=None)
    per_video, videos = [], []
    for video in chosen:
        track_ids, points, occluded = load_tracks(session, video, tracks)
        stats = video_stats(video.name, points / (video.width, video.height), occluded)
        videos.append(stats)
        per_video.append(
            {
                "video_id": video.id,
                "name": video.name,
                "points": stats.n_points,
                "clusters": stats.n_clusters,
                "track_ids": track_ids,
                "diameter": [None if np.isnan(d) else float(d) for d in stats.diameters],
                "segments": [int(s) for s in stats.segments],
                "occluded_fraction": [float(f) for f in stats.occluded_fraction],
                "cluster": [int(c) for c in stats.cluster_labels],
            }
        )
    dataset = DatasetStats(tuple(videos))
    summary = {
        "project_id": project_id,
        "tracks": tracks,
        "note": None if chosen else _empty_note(tracks),
        "videos": len(chosen),
        "points": int(dataset.points_per_video.sum()),
        "points_per_video": _distribution(dataset.points_per_video),
        "diameter": _distribution(dataset.diameters),
        "segments": _distribution(dataset.segments),
        "occluded_fraction": _distribution(dataset.occluded_fraction),
        "clusters_per_video": _distribution(dataset.clusters_per_video),
        "skipped": skipped,
        "per_video": per_video,
    }
    return summary, dataset


def stats_png(dataset: DatasetStats) -> bytes:
    """The statistics' histograms as PNG bytes (``model.tapvid.plots.plot_stats``)."""
    from model.tapvid.plots import plot_stats  # matplotlib only when a plot is asked for

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "stats.png"
        plot_stats(dataset, path)
        return path.read_bytes()
