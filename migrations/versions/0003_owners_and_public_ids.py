"""owners and opaque public ids: jobs, sweeps and schedules record the principal that created
them; URLs carry a random public id; idempotency keys are unique per owner

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 15:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from service.models import new_public_id

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = {"jobs": "job", "sweeps": "swp", "schedules": "sch"}


def upgrade() -> None:
    conn = op.get_bind()
    for table in TABLES:
        with op.batch_alter_table(table) as b:
            b.add_column(sa.Column("public_id", sa.String(length=40), nullable=True))
            b.add_column(
                sa.Column("owner", sa.String(length=100), nullable=False, server_default="")
            )
    for table, prefix in TABLES.items():  # existing rows: fresh random ids, owner ""
        t = sa.table(table, sa.column("id", sa.Integer), sa.column("public_id", sa.String))
        for (row_id,) in conn.execute(sa.select(t.c.id)).all():
            conn.execute(t.update().where(t.c.id == row_id).values(public_id=new_public_id(prefix)))
    for table in TABLES:
        with op.batch_alter_table(table) as b:
            b.alter_column("public_id", existing_type=sa.String(length=40), nullable=False)
            b.create_unique_constraint(f"uq_{table}_public_id", ["public_id"])
            b.create_index(f"ix_{table}_owner", ["owner"], unique=False)
    with op.batch_alter_table("jobs") as b:
        b.drop_constraint("uq_jobs_idempotency_key", type_="unique")
        b.create_unique_constraint("uq_jobs_owner_idempotency_key", ["owner", "idempotency_key"])


def downgrade() -> None:
    # one global key again: a key that several owners used stays with its first job only
    op.execute(
        "UPDATE jobs SET idempotency_key = NULL WHERE idempotency_key IS NOT NULL AND id NOT IN "
        "(SELECT MIN(id) FROM jobs WHERE idempotency_key IS NOT NULL GROUP BY idempotency_key)"
    )
    with op.batch_alter_table("jobs") as b:
        b.drop_constraint("uq_jobs_owner_idempotency_key", type_="unique")
        b.create_unique_constraint("uq_jobs_idempotency_key", ["idempotency_key"])
    for table in TABLES:
        with op.batch_alter_table(table) as b:
            b.drop_index(f"ix_{table}_owner")
            b.drop_constraint(f"uq_{table}_public_id", type_="unique")
            b.drop_column("owner")
            b.drop_column("public_id")
