"""TAP-Net in the service: machine-made suggestions, scores of submitted tracks, review order

Revision ID: 0005
Revises: 0004

- ``suggestions``: pre-labels (one predicted track per query point) with provenance (model,
  checkpoint SHA-256, who asked, when) and, once accepted, the track made from it;
- ``track_scores``: the model's disagreement with each submitted revision of a track;
- ``projects.review_order``: ``submitted`` (default) or ``model_score``.

Written beside ``0004`` (double annotation); the two touch different tables.
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def _fk(name: str, table: str, ondelete: str = "SET NULL", **kwargs: object) -> sa.Column:
    return sa.Column(name, sa.Integer(), sa.ForeignKey(f"{table}.id", ondelete=ondelete), **kwargs)


def upgrade() -> None:
    with op.batch_alter_table("projects", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column(
                "review_order", sa.String(length=16), nullable=False, server_default="submitted"
            )
        )
    op.create_table(
        "suggestions",
        sa.Column("id", sa.Integer(), primary_key=True),
        _fk("video_id", "videos", "CASCADE", nullable=False, index=True),
        _fk("object_id", "objects"),
        _fk("job_id", "jobs"),
        sa.Column("query", sa.JSON(), nullable=False),
        sa.Column("points", sa.JSON(), nullable=False),
        sa.Column("occluded", sa.JSON(), nullable=False),
        sa.Column("confidence", sa.JSON(), nullable=False),
        sa.Column("model", sa.String(length=64), nullable=False),
        sa.Column("checkpoint_sha256", sa.String(length=64), nullable=True),
        sa.Column("status", sa.String(length=16), nullable=False),
        _fk("track_id", "tracks"),
        _fk("accepted_by", "users"),
        sa.Column("accepted_at", sa.DateTime(timezone=True), nullable=True),
        _fk("created_by", "users"),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "track_scores",
        sa.Column("id", sa.Integer(), primary_key=True),
        _fk("track_id", "tracks", "CASCADE", nullable=False, index=True),
        sa.Column("revision", sa.Integer(), nullable=False),
        sa.Column("score", sa.Float(), nullable=False),
        sa.Column("suspicious_frames", sa.JSON(), nullable=False),
        sa.Column("per_frame_distance", sa.JSON(), nullable=False),
        sa.Column("occlusion_disagreement", sa.JSON(), nullable=False),
        sa.Column("model", sa.String(length=64), nullable=False),
        sa.Column("checkpoint_sha256", sa.String(length=64), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint("track_id", "revision"),
    )


def downgrade() -> None:
    op.drop_table("track_scores")
    op.drop_table("suggestions")
    # Not a batch (copy-and-drop) on SQLite: dropping ``projects`` there cascades to every
    # video and track. SQLite drops a plain column in place since 3.35.
    op.drop_column("projects", "review_order")
