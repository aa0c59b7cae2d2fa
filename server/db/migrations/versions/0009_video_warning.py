"""``videos.warning``: a ready video whose file gave fewer frames than it states

Revision ID: 0009
Revises: 0008
"""

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("videos", sa.Column("warning", sa.Text(), nullable=True))


def downgrade() -> None:
    op.drop_column("videos", "warning")  # in place on SQLite >= 3.35, as in 0006
