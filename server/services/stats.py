"""A project's dataset statistics, the request side (``server.api.routes.stats`` and the CLI's
``stats``): the project checked, the numbers computed by ``server.datasets.stats``."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from model.tapvid import DatasetStats
from server.datasets.stats import project_stats
from server.schemas.exports import TrackSelection
from server.services.projects import get_project


def stats(
    session: Session, *, project_id: int, tracks: TrackSelection
) -> tuple[dict[str, Any], DatasetStats]:
    """The project's dataset statistics, JSON-ready and for ``model.tapvid.plots``."""
    get_project(session, project_id=project_id)
    return project_stats(session, project_id=project_id, tracks=tracks)
