"""Fetching one row by id for the services, or a 404 that names it: written once here.

``lock`` is SQLAlchemy's ``with_for_update``: ``True`` reads the row ``FOR UPDATE``, a dict
such as ``{"key_share": True}`` a weaker row lock (SQLite, whose write transaction holds the
whole database, omits the clause). A locked read also refreshes a row the session holds
already: what was read before the lock was granted may have changed while it waited.
"""

from __future__ import annotations

from typing import TypeVar

from sqlalchemy.orm import Session

from server.errors import NotFound

Row = TypeVar("Row")


def get_or_404(
    session: Session,
    model: type[Row],
    row_id: int,
    *,
    what: str,
    lock: bool | dict[str, bool] | None = None,
) -> Row:
    """The ``model`` row with primary key ``row_id``; ``NotFound`` ("<what> <id> does not
    exist") when there is none."""
    row = session.get(model, row_id, with_for_update=lock or None, populate_existing=bool(lock))
    if row is None:
        raise NotFound(f"{what} {row_id} does not exist")
    return row
