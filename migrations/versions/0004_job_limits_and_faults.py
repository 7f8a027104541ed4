"""jobs: admission cost estimate, measured progress rate, infrastructure-error backoff

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 14:45:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("estimated_cost_s", sa.Float(), nullable=True))
        batch.add_column(sa.Column("progress_rate", sa.Float(), nullable=True))
        batch.add_column(sa.Column("run_after", sa.Float(), nullable=True))
        batch.add_column(
            sa.Column("infra_errors", sa.Integer(), server_default="0", nullable=False)
        )


def downgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_column("infra_errors")
        batch.drop_column("run_after")
        batch.drop_column("progress_rate")
        batch.drop_column("estimated_cost_s")
