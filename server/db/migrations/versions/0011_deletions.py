"""``deleted_at``/``deleted_by`` on tracks and objects: deleting keeps them restorable

Revision ID: 0011
Revises: 0010

Plain ``ADD COLUMN`` (no batch copy of the tables: dropping the old ``tracks`` on SQLite would
cascade to every revision and round), so ``deleted_by`` is a user id without a foreign key
(SQLite cannot add one in place).
"""

import sqlalchemy as sa
from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None

TABLES = ("tracks", "objects")


def upgrade() -> None:
    for table in TABLES:
        op.add_column(table, sa.Column("deleted_at", sa.DateTime(timezone=True), nullable=True))
        op.add_column(table, sa.Column("deleted_by", sa.Integer(), nullable=True))
        op.create_index(f"ix_{table}_deleted_at", table, ["deleted_at"])


def downgrade() -> None:
    for table in TABLES:  # in place on SQLite >= 3.35, as in 0006
        op.drop_index(f"ix_{table}_deleted_at", table_name=table)
        op.drop_column(table, "deleted_by")
        op.drop_column(table, "deleted_at")
