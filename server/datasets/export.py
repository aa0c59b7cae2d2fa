"""Exporting a project's tracks as a TAP-Vid dataset: which videos and tracks, writing the
formats, zipping shards, and keeping the media store bounded.

Which tracks: ``"accepted"`` (the default) takes the tracks in state ``accepted``, ``"all"``
every track whatever its state. A video without such a track, or not ready, is left out of
exports and statistics (``server.datasets.stats`` selects with the same functions) and
listed under ``skipped`` with the reason; when nothing is left the export is an empty
(valid) dataset and its ``note`` says why.

Export: videos in id order, tracks in id order, each track's stored dense ``points`` and
``occluded`` (pixels become normalised ``(x / W, y / H)``; points on occluded frames are
filled by the writers' rule: the nearest visible frame's position, ``(0, 0)`` for a track
never visible). A video's name is its name in the dataset; a name that several exported
videos share gets `` (video <id>)`` appended, so names stay unique. Memory is bounded by one
video: frames are read from the media store a video at a time and the writers stream.
``tapvid-kinetics`` shards are zipped (into ``<stem>/0000_of_0010.pkl`` ...) for download.
Only the newest ``exports_keep`` finished exports of a project keep their files
(``prune_exports``, which the export job calls).
"""

from __future__ import annotations

import os
import zipfile
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from model.tapvid import WRITERS, KineticsWriter
from model.tapvid.formats import Format
from model.tapvid.writers import Resolution
from server.db.engine import Database
from server.db.models import DoubleTrack, Export, Job, Track, Video, utcnow
from server.media import MediaStore, decode_frame
from server.schemas.exports import TrackSelection

FrameProgress = Callable[[int, int], None]  # (frames done, frames in all)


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


def empty_note(tracks: TrackSelection) -> str:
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
    for t, data in enumerate(media.read_frames(video.id, video.n_frames, video.frame_ext)):
        yield decode_frame(data, f"video {video.id}: frame {t}")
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
        "note": None if chosen else empty_note(tracks),
    }


def zip_shards(folder: Path, archive: Path) -> None:
    """Zip the shard files of ``folder`` as ``<archive stem>/<shard>`` (stored, not deflated:
    pickled JPEGs do not compress)."""
    partial = archive.with_name(archive.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_STORED, allowZip64=True) as out:
        for shard in sorted(folder.iterdir()):
            out.write(shard, f"{archive.stem}/{shard.name}")
    os.replace(partial, archive)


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
        media.remove_export(export.id)
    return [export.id for export in pruned]
