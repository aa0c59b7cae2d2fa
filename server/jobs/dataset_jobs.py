"""The dataset job bodies: ``export`` (write an export's file and summary) and ``import``
(read an upload into videos and tracks), each with what its final failure undoes. The work
itself is in ``server.datasets.export`` and ``server.datasets.imports``; the table of kinds
is ``server.jobs.registry``."""

from __future__ import annotations

import shutil
from typing import Any

from sqlalchemy import update

from server.datasets.export import prune_exports, write_export, zip_shards
from server.datasets.imports import import_dataset
from server.db.models import Export
from server.jobs.context import JobContext


def run_export(context: JobContext, payload: dict[str, Any]) -> None:
    """The ``export`` job: write the export's file under ``exports/<id>/`` and its summary."""
    export_id = int(payload["export_id"])
    with context.db.read() as session:
        export = session.get(Export, export_id)
        if export is None:
            raise RuntimeError(f"export {export_id} no longer exists")
    kinetics = export.format == "tapvid-kinetics"
    with context.media.writing_export(export_id) as folder:  # S3: uploaded at the end
        target = folder / export.filename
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


def fail_export(context: JobContext, payload: dict[str, Any], error: str) -> None:
    context.media.remove_export(int(payload["export_id"]))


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
    context.media.remove_import(int(payload["import_id"]))
