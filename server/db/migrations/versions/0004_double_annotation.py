"""Independent double annotation for inter-rater agreement (issue 6, item 4)

Revision ID: 0004
Revises: 0003

- ``double_annotations``: a video marked by a lead, with the first round's query points and
  the second annotator once one has claimed its ``double`` task;
- ``double_tracks``: the second annotator's track of each query point, paired with the
  first-round track it is compared with.
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def _user(name: str) -> sa.Column:
    return sa.Column(name, sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"))


def upgrade() -> None:
    op.create_table(
        "double_annotations",
        sa.Column("id", sa.Integer(), primary_key=True),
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
            unique=True,
        ),
        sa.Column("task_id", sa.Integer(), sa.ForeignKey("tasks.id", ondelete="SET NULL")),
        sa.Column("queries", sa.JSON(), nullable=False),
        _user("second_annotator_id"),
        _user("created_by"),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "double_tracks",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "double_id",
            sa.Integer(),
            sa.ForeignKey("double_annotations.id", ondelete="CASCADE"),
            nullable=False,
            index=True,
        ),
        sa.Column("query_index", sa.Integer(), nullable=False),
        sa.Column(
            "first_track_id",
            sa.Integer(),
            sa.ForeignKey("tracks.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column(
            "second_track_id",
            sa.Integer(),
            sa.ForeignKey("tracks.id", ondelete="CASCADE"),
            nullable=False,
            unique=True,
        ),
        sa.UniqueConstraint("double_id", "query_index"),
    )


def downgrade() -> None:
    # Without these tables the second annotations would become ordinary, visible draft
    # tracks (and their tasks unknown kinds): remove them (revisions cascade) with the tables.
    op.execute("DELETE FROM tracks WHERE id IN (SELECT second_track_id FROM double_tracks)")
    op.execute("DELETE FROM tasks WHERE kind = 'double'")
    op.drop_table("double_tracks")
    op.drop_table("double_annotations")
