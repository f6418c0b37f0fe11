"""Studies: a named set of experiments (settings of varied spec fields, and baselines).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-21
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from backend.models import UTCDateTime

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("spec", sa.Text(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("cancelled_at", UTCDateTime(), nullable=True),
        sa.Column("code_version", sa.String(100), nullable=False),
    )
    op.create_table(
        "study_members",
        sa.Column(
            "study_id",
            sa.Integer(),
            sa.ForeignKey("studies.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("position", sa.Integer(), primary_key=True),
        sa.Column(
            "experiment_id",
            sa.Integer(),
            sa.ForeignKey("experiments.id", ondelete="SET NULL"),
            nullable=True,
        ),
        sa.Column("label", sa.String(300), nullable=False),
        sa.Column("axis_values", sa.Text(), nullable=False),
        sa.Column("baseline", sa.String(100), nullable=True),
    )
    op.create_index("ix_study_members_experiment_id", "study_members", ["experiment_id"])


def downgrade() -> None:
    op.drop_index("ix_study_members_experiment_id", table_name="study_members")
    op.drop_table("study_members")
    op.drop_table("studies")
