"""The persistence model: users and tokens, runs and everything a run produces.

Shared by the API and the workers (the HTTP layer is not). Uniqueness constraints carry the
idempotency of the pipeline: a candidate is (run, generation, index), a told generation is
(run, index), a checkpoint is (run, generation), an event is (run, seq).
"""

from __future__ import annotations

import datetime as dt
from typing import Any, cast

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, column_property, mapped_column, relationship
from sqlalchemy.types import TypeDecorator

from backend.db import Base


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


class UTCDateTime(TypeDecorator[dt.datetime]):
    """Timezone-aware datetimes on every backend (SQLite stores them naive, as UTC)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):  # type: ignore[no-untyped-def]
        if value is not None and value.tzinfo is not None:
            value = value.astimezone(dt.UTC)
        return value

    def process_result_value(self, value, dialect):  # type: ignore[no-untyped-def]
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=dt.UTC)
        return value


# SQLite's INTEGER PRIMARY KEY autoincrements only as plain INTEGER.
BigId = BigInteger().with_variant(Integer(), "sqlite")


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    is_admin: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class ApiToken(Base):
    """A bearer token, stored as SHA-256 of the secret; `lookup` finds the row."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100), default="")
    lookup: Mapped[str] = mapped_column(String(32), unique=True)
    digest: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    last_used_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)

    user: Mapped[User] = relationship(lazy="joined", innerjoin=True)


class Run(Base):
    __tablename__ = "runs"
    __table_args__ = (
        Index("ix_runs_state_created_at", "state", "created_at"),
        Index("ix_runs_owner_id_created_at", "owner_id", "created_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    parent_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", ondelete="SET NULL"), nullable=True
    )
    preset: Mapped[str] = mapped_column(String(64), index=True)
    config: Mapped[dict[str, Any]] = mapped_column(JSON)  # RunConfig, defaults filled in
    sim: Mapped[dict[str, Any]] = mapped_column(JSON)  # the preset's overridden fields
    seed: Mapped[int] = mapped_column(BigInteger)
    code_version: Mapped[str] = mapped_column(String(64))
    state: Mapped[str] = mapped_column(String(16), index=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    updated_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    # progress
    generation: Mapped[int] = mapped_column(Integer, default=0)  # generations told so far
    max_generations: Mapped[int] = mapped_column(Integer)
    evaluations: Mapped[int] = mapped_column(Integer, default=0)
    best_cost: Mapped[float | None] = mapped_column(Float, nullable=True)
    best_generation: Mapped[int | None] = mapped_column(Integer, nullable=True)
    best_values: Mapped[dict[str, float] | None] = mapped_column(JSON, nullable=True)
    best_metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    stop_reason: Mapped[str | None] = mapped_column(String(64), nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    # liveness: any committed candidate or generation moves it; the watchdog reads it
    progress_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    watchdog_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    # when a mid-run recording of the best was last asked for (`pipeline.recording_due`)
    record_sent_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    event_seq: Mapped[int] = mapped_column(Integer, default=0)
    # stages (a run without stages is one): the current one, and the generation each began
    # with (null: [0], a run stored before stages existed); changed by backend/runs/state.py
    stage: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    stage_starts: Mapped[list[int] | None] = mapped_column(JSON, nullable=True)
    model_mjcf: Mapped[str | None] = mapped_column(Text, nullable=True, deferred=True)
    # a warm-started run's source gait, recorded when the run starts (gzip-compressed JSON)
    source_recording: Mapped[bytes | None] = mapped_column(
        LargeBinary, nullable=True, deferred=True
    )
    # organising (the owner's): Markdown notes, and when the run was archived (hidden from
    # the runs list by default); its tags are rows of run_tags
    notes: Mapped[str] = mapped_column(Text, default="", server_default="")
    archived_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)

    owner: Mapped[User] = relationship(lazy="joined", innerjoin=True)
    tag_rows: Mapped[list[RunTag]] = relationship(
        lazy="selectin", cascade="all, delete-orphan", order_by="RunTag.tag"
    )
    # in the class body model_mjcf is still the MappedColumn, not the attribute mypy sees
    has_model: Mapped[bool] = column_property(cast(Any, model_mjcf).column.isnot(None))


class RunTag(Base):
    """One tag of a run (lower case, unique per run); the runs list filters by them."""

    __tablename__ = "run_tags"
    __table_args__ = (UniqueConstraint("run_id", "tag"), Index("ix_run_tags_tag", "tag"))

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    tag: Mapped[str] = mapped_column(String(40))


class Candidate(Base):
    """One parameter vector of one generation; cost is NULL until it is evaluated."""

    __tablename__ = "candidates"
    __table_args__ = (UniqueConstraint("run_id", "generation", "index"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    generation: Mapped[int] = mapped_column(Integer)
    index: Mapped[int] = mapped_column(Integer)
    z: Mapped[list[float]] = mapped_column(JSON)  # normalized, as CMA-ES asked it
    values: Mapped[dict[str, float]] = mapped_column(JSON)
    cost: Mapped[float | None] = mapped_column(Float, nullable=True)
    breakdown: Mapped[dict[str, float] | None] = mapped_column(JSON, nullable=True)
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    worker: Mapped[str | None] = mapped_column(String(200), nullable=True)
    wall_time_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    evaluated_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    # the worker (`WorkerBeat.name`) whose task holds it while it has no cost; NULL once costed
    claimed_by: Mapped[str | None] = mapped_column(String(200), nullable=True)


class WorkerBeat(Base):
    """A started worker (the Celery worker process, parent of its pool) and its heartbeat.

    Every worker beats every `heartbeat_interval_s`; one silent for `worker_gone_after_s` is
    gone, and the first live worker to notice (a compare-and-set on `gone_at`) re-dispatches
    the evaluations it held (`Candidate.claimed_by`). A name is unique per start."""

    __tablename__ = "workers"

    name: Mapped[str] = mapped_column(String(200), primary_key=True)
    hostname: Mapped[str] = mapped_column(String(200))
    pid: Mapped[int] = mapped_column(Integer)
    concurrency: Mapped[int] = mapped_column(Integer)
    started_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    beat_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    gone_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class Generation(Base):
    """A told generation: its summary, persisted with the checkpoint in one transaction."""

    __tablename__ = "generations"
    __table_args__ = (UniqueConstraint("run_id", "index"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    best_cost: Mapped[float] = mapped_column(Float)
    median_cost: Mapped[float] = mapped_column(Float)
    worst_cost: Mapped[float] = mapped_column(Float)
    best_index: Mapped[int] = mapped_column(Integer)
    best_breakdown: Mapped[dict[str, float]] = mapped_column(JSON)
    best_metrics: Mapped[dict[str, Any]] = mapped_column(JSON)
    run_best_cost: Mapped[float] = mapped_column(Float)
    sigma: Mapped[float | None] = mapped_column(Float, nullable=True)
    wall_time_s: Mapped[float] = mapped_column(Float)
    worker: Mapped[str | None] = mapped_column(String(200), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    stage: Mapped[int] = mapped_column(Integer, default=0, server_default="0")


class Checkpoint(Base):
    """CMA-ES state after `generation` generations were told (0 = fresh)."""

    __tablename__ = "checkpoints"
    __table_args__ = (UniqueConstraint("run_id", "generation"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    generation: Mapped[int] = mapped_column(Integer)
    blob: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class Recording(Base):
    """The best gait re-simulated with recording on; `data` is gzip-compressed JSON."""

    __tablename__ = "recordings"
    __table_args__ = (UniqueConstraint("run_id", "generation"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    generation: Mapped[int] = mapped_column(Integer)
    cost: Mapped[float] = mapped_column(Float)
    data: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class ShareLink(Base):
    """Read-only access to one run; the token is stored hashed like an API token."""

    __tablename__ = "share_links"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    created_by: Mapped[int] = mapped_column(ForeignKey("users.id"))
    label: Mapped[str] = mapped_column(String(200), default="")
    lookup: Mapped[str] = mapped_column(String(32), unique=True)
    digest: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class Event(Base):
    """What listeners of a run hear, in order: `seq` is the SSE event id."""

    __tablename__ = "events"
    __table_args__ = (UniqueConstraint("run_id", "seq"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    kind: Mapped[str] = mapped_column(String(32))
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


# ---------------------------------------------------------------------------- webhooks
class Webhook(Base):
    """A user's webhook: where the notifications of their runs are POSTed, signed with
    `secret` (HMAC-SHA256; kept as given out, since signing needs it, and never shown again)."""

    __tablename__ = "webhooks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    url: Mapped[str] = mapped_column(String(2000))
    description: Mapped[str] = mapped_column(String(200), default="")
    secret: Mapped[str] = mapped_column(String(100))
    events: Mapped[list[str]] = mapped_column(JSON)  # the event kinds it is sent
    # a run.stagnated notice after this many generations without improvement
    stagnation_generations: Mapped[int] = mapped_column(Integer, default=20)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class WebhookDelivery(Base):
    """One notification to one webhook: its body fixed when it is created (every attempt
    sends the same), sent by the worker's delivery task until it succeeds or its attempts
    are spent. `key` makes a notice idempotent: one delivery per webhook and key."""

    __tablename__ = "webhook_deliveries"
    __table_args__ = (
        UniqueConstraint("webhook_id", "key"),
        Index("ix_webhook_deliveries_state_next_attempt_at", "state", "next_attempt_at"),
    )

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    webhook_id: Mapped[int] = mapped_column(ForeignKey("webhooks.id", ondelete="CASCADE"))
    run_id: Mapped[int | None] = mapped_column(
        ForeignKey("runs.id", ondelete="SET NULL"), nullable=True, index=True
    )
    event: Mapped[str] = mapped_column(String(32))
    key: Mapped[str] = mapped_column(String(200))
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16), default="pending")  # delivered | failed
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    next_attempt_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    finished_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class WebhookAttempt(Base):
    """One try of a delivery: the receiver's status code, or the error that stopped it."""

    __tablename__ = "webhook_attempts"
    __table_args__ = (UniqueConstraint("delivery_id", "attempt"),)

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    delivery_id: Mapped[int] = mapped_column(
        ForeignKey("webhook_deliveries.id", ondelete="CASCADE")
    )
    attempt: Mapped[int] = mapped_column(Integer)  # 1, 2, …
    status_code: Mapped[int | None] = mapped_column(Integer, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    duration_ms: Mapped[float] = mapped_column(Float)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class RunMilestone(Base):
    """What happened to a run once only: the first generation whose best passes the 20 s
    criteria (`criteria_met`), stored when it is told, whether or not a webhook hears of it."""

    __tablename__ = "run_milestones"
    __table_args__ = (UniqueConstraint("run_id", "kind"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(32))
    generation: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
