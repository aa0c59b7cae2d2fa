"""The three-stage workflow: tasks with leases, review rounds, comments and activity

Revision ID: 0003
Revises: 0002

- ``projects``: ``min_review_rounds``, ``lease_minutes`` and ``idle_seconds`` (accounting);
- ``review_rounds``: one row per submitted round of a track, with its verdict and diff;
- ``tasks``: queued work (objects per video, points per object, review per round);
- ``track_comments``: notes pinned to a frame;
- ``activity``: claims, heartbeats and other moments of work, for active-time accounting.
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def _user(name: str) -> sa.Column:
    return sa.Column(name, sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"))


def upgrade() -> None:
    with op.batch_alter_table("projects", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("min_review_rounds", sa.Integer(), nullable=False, server_default="1")
        )
        batch_op.add_column(
            sa.Column("lease_minutes", sa.Integer(), nullable=False, server_default="30")
        )
        batch_op.add_column(
            sa.Column("idle_seconds", sa.Integer(), nullable=False, server_default="120")
        )

    op.create_table(
        "review_rounds",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "track_id",
            sa.Integer(),
            sa.ForeignKey("tracks.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("start_revision", sa.Integer(), nullable=False),
        sa.Column("submitted_revision", sa.Integer(), nullable=False),
        _user("submitted_by"),
        sa.Column("submitted_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("editors", sa.JSON(), nullable=False),
        sa.Column("excluded", sa.JSON(), nullable=False),
        sa.Column("points", sa.JSON(), nullable=False),
        sa.Column("diff", sa.JSON(), nullable=False),
        _user("reviewer_id"),
        sa.Column("verdict", sa.String(length=16), nullable=True),
        sa.Column("result_revision", sa.Integer(), nullable=True),
        sa.Column("comment", sa.Text(), nullable=True),
        sa.Column("reviewed_at", sa.DateTime(timezone=True), nullable=True),
        sa.UniqueConstraint("track_id", "number"),
    )
    op.create_table(
        "tasks",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("key", sa.String(length=64), nullable=False, unique=True),
        sa.Column(
            "project_id",
            sa.Integer(),
            sa.ForeignKey("projects.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column(
            "video_id",
            sa.Integer(),
            sa.ForeignKey("videos.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("object_id", sa.Integer(), sa.ForeignKey("objects.id", ondelete="CASCADE")),
        sa.Column("track_id", sa.Integer(), sa.ForeignKey("tracks.id", ondelete="CASCADE")),
        sa.Column("round_id", sa.Integer(), sa.ForeignKey("review_rounds.id", ondelete="CASCADE")),
        sa.Column("status", sa.String(length=16), nullable=False, index=True),
        _user("assignee_id"),
        sa.Column("lease_expires_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("claimed_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "track_comments",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "track_id",
            sa.Integer(),
            sa.ForeignKey("tracks.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column("t", sa.Integer(), nullable=False),
        sa.Column("text", sa.Text(), nullable=False),
        _user("author_id"),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "activity",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "user_id",
            sa.Integer(),
            sa.ForeignKey("users.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column(
            "project_id",
            sa.Integer(),
            sa.ForeignKey("projects.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column(
            "video_id", sa.Integer(), sa.ForeignKey("videos.id", ondelete="CASCADE"), nullable=False
        ),
        sa.Column("task_id", sa.Integer(), sa.ForeignKey("tasks.id", ondelete="SET NULL")),
        sa.Column("stage", sa.String(length=16), nullable=False),
        sa.Column("action", sa.String(length=16), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
    )


def downgrade() -> None:
    # Plain column drops, not batches: a batch recreates the table on SQLite, and dropping
    # the old one cascades to the rows that reference it (every video, track...).
    op.drop_table("activity")
    op.drop_table("track_comments")
    op.drop_table("tasks")
    op.drop_table("review_rounds")
    op.drop_column("projects", "idle_seconds")
    op.drop_column("projects", "lease_minutes")
    op.drop_column("projects", "min_review_rounds")
