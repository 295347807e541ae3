"""staged runs: the run's current stage and the generation each stage began with, and each
told generation's stage

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15 17:20:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # runs and generations stored before stages existed are in their run's one stage, 0
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("stage", sa.Integer(), server_default="0", nullable=False))
        batch_op.add_column(sa.Column("stage_starts", sa.JSON(), nullable=True))
    with op.batch_alter_table("generations", schema=None) as batch_op:
        batch_op.add_column(sa.Column("stage", sa.Integer(), server_default="0", nullable=False))


def downgrade() -> None:
    with op.batch_alter_table("generations", schema=None) as batch_op:
        batch_op.drop_column("stage")
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.drop_column("stage_starts")
        batch_op.drop_column("stage")
