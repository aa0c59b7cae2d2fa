"""``videos.flow_engine``: the engine (with its preset) that computed a video's stored flow

Revision ID: 0013
Revises: 0012

Flow stored before this revision has none recorded (NULL): it was the default engine of its
time, DIS.
"""

import sqlalchemy as sa
from alembic import op

revision = "0013"
down_revision = "0012"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("videos", sa.Column("flow_engine", sa.String(32), nullable=True))


def downgrade() -> None:
    op.drop_column("videos", "flow_engine")  # in place on SQLite >= 3.35, as in 0006
