"""``videos.stated_fps``: the frame rate a file states, where its timestamps disagree

Revision ID: 0010
Revises: 0009
"""

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("videos", sa.Column("stated_fps", sa.Float(), nullable=True))


def downgrade() -> None:
    op.drop_column("videos", "stated_fps")  # in place on SQLite >= 3.35, as in 0006
