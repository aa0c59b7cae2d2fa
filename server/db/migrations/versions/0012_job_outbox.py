"""``jobs.sent_at`` and ``jobs.heartbeat_at``: the jobs table as the job engine's outbox

Revision ID: 0012
Revises: 0011

A queued job with no ``sent_at`` has not been handed to its queue yet (the dispatcher of
``server.jobs.worker`` does so); a running job whose ``heartbeat_at`` is older than the lease
lost its worker and runs again. Jobs queued before this revision are sent on the first start;
jobs left running (no heartbeat) run again then.
"""

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("jobs", sa.Column("sent_at", sa.DateTime(timezone=True), nullable=True))
    op.add_column("jobs", sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    op.drop_column("jobs", "heartbeat_at")  # in place on SQLite >= 3.35, as in 0006
    op.drop_column("jobs", "sent_at")
