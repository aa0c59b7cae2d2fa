"""Export retention: ``exports.removed_at``, when the export's file was deleted

Revision ID: 0006
Revises: 0005

Only the newest ``TAPVID_EXPORTS_KEEP`` finished exports of a project keep their files; the
older ones stay listed with the time their file went.
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("exports", sa.Column("removed_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    # A plain column drop: SQLite drops it in place since 3.35 (a batch copy of ``exports``
    # is not needed).
    op.drop_column("exports", "removed_at")
