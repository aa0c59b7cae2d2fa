"""Scoped keys: ``api_tokens.scope``, for short-lived download links

Revision ID: 0007
Revises: 0006

A row with a scope (``export:<id>``) is a key for that one download, never a bearer token.
"""

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("api_tokens", sa.Column("scope", sa.String(length=64), nullable=True))


def downgrade() -> None:
    op.drop_column("api_tokens", "scope")  # in place on SQLite >= 3.35, as in 0006
