"""Period results: the indicators as a JSON column, which the driver reads into a dict (no
more joining the rows' text into one document to parse it).

The stored text is the same JSON object; SQLite keeps it as it is (the table is rebuilt with
the column's new type and every row copied), PostgreSQL converts it with `values::json` (the
`json` type keeps the text as written, so every float reads back bit for bit).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-21
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("period_results") as batch:
        batch.alter_column(
            "values",
            existing_type=sa.Text(),
            type_=sa.JSON(),
            existing_nullable=False,
            postgresql_using='"values"::json',
        )


def downgrade() -> None:
    with op.batch_alter_table("period_results") as batch:
        batch.alter_column(
            "values",
            existing_type=sa.JSON(),
            type_=sa.Text(),
            existing_nullable=False,
            postgresql_using='"values"::text',
        )
