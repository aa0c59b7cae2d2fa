"""The ids the API accepts, defined once: every path and query id is an ``Id``, and so is
every body field that names a row.

Every table's id is an ``INTEGER`` column: 32-bit on PostgreSQL, 64-bit on SQLite. An id past
that range never names a row, but passed on to the database it fails there (an overflow in
the driver, a 500) instead of saying what is wrong, so ``Id`` refuses it at the edge with a
422 that names the parameter and the range, the same on both databases. Autoincrement ids
start at 1.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

DB_INT_MAX = 2**31 - 1  # PostgreSQL's INTEGER; SQLite's holds it too

Id = Annotated[int, Field(ge=1, le=DB_INT_MAX)]
