"""Typed settings, read from `GAITLAB_*` environment variables (or a `.env` file).

The embedded default needs no server: SQLite under ./var and kombu's filesystem broker.
Production sets `GAITLAB_DATABASE_URL=postgresql+psycopg://…` and `GAITLAB_BROKER_URL=redis://…`.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1"}
RATE = re.compile(r"^\s*(\d+)\s*/\s*(\d*\.?\d*)\s*(s|sec|second|m|min|minute|h|hour)s?\s*$")
UNIT_S = {"s": 1, "sec": 1, "second": 1, "m": 60, "min": 60, "minute": 60, "h": 3600, "hour": 3600}


def parse_rate(text: str) -> tuple[int, float] | None:
    """`"30/minute"` → (30, 60.0): at most 30 in any 60 s; also `"5/10s"`, `"100/hour"`.
    `"off"` (or `"0/minute"`) → None: no limit."""
    if text.strip().lower() in ("off", "none", ""):
        return None
    match = RATE.match(text.lower())
    if match is None:
        raise ValueError(f"expected a rate like '30/minute' or '5/10s' or 'off', got {text!r}")
    count, multiple, unit = match.groups()
    window = float(multiple or 1) * UNIT_S[unit]
    if window < 1 or window != int(window):
        raise ValueError(f"the window of {text!r} is not a whole number of seconds")
    return (int(count), window) if int(count) > 0 else None


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GAITLAB_", env_file=".env", extra="ignore")

    var_dir: Path = Path("var")
    database_url: str | None = None  # default: sqlite:///<var_dir>/gaitlab.sqlite
    broker_url: str | None = None  # default: kombu filesystem transport under <var_dir>/broker
    result_backend: str | None = None  # for the stateless evaluate_batch task only
    redis_url: str | None = None  # pub/sub wake-ups for SSE; default: broker_url if redis://

    host: str = "127.0.0.1"
    port: int = 8000
    public_url: str | None = None  # e.g. https://gait.example.org, used in share links
    admin_token: str | None = None  # fixed admin token (required for a public bind)
    secret_key: str | None = None  # alternative proof that auth was configured on purpose
    cors_origins: list[str] = Field(default_factory=list)
    max_body_bytes: int = 1 << 20
    # a request whose body pauses longer than this is answered 408 and let go
    request_body_timeout_s: float = Field(default=30.0, gt=0)
    # what one user may create, in a moving window (whatever the number of their tokens);
    # held in Redis when redis_url is set (so it holds across API processes), else in the
    # process: runs (POST /api/runs and clones) and API tokens (POST /api/tokens)
    run_create_rate: str = "30/minute"
    token_create_rate: str = "10/hour"
    # runs one user may have QUEUED or RUNNING at once (0 = no cap); past it a 409
    max_active_runs: int = Field(default=20, ge=0)
    # API tokens one user may hold unrevoked (0 = no cap); past it a 409
    max_tokens_per_user: int = Field(default=50, ge=0)
    # names this deployment's keys and channels in a Redis it may share with others
    deployment: str = Field(default="gaitlab", pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    # who may read a run: its owner (and admins, and its share links), or every signed-in
    # user ("lab"); changing a run is always for its owner or an admin
    run_visibility: Literal["owner", "lab"] = "owner"

    # worker
    queue: str = "gaitlab"  # the Celery queue runs are dispatched on
    task_time_limit_s: int = 600  # hard limit per evaluation task
    worker_max_tasks_per_child: int = 200
    eval_chunk_size: int = 0  # candidates per evaluation task; 0 = popsize / (2 · CPUs)
    # filesystem broker only: the consumer polls every `broker_active_polling_interval_s`
    # while messages come and go, backing off to `broker_polling_interval_s` when idle
    broker_polling_interval_s: float = Field(default=0.1, gt=0)
    broker_active_polling_interval_s: float = Field(default=0.005, gt=0)
    visibility_timeout_s: int = 3600  # redis: unacked messages come back after this
    recordings_kept: int = 3
    record_every_s: float = 30.0  # the best gait is re-recorded at most this often while running
    warm_up: bool = True  # compile the simulation in the worker's parent before forking
    # the simulation is throughput work, the API latency work: on a machine both share, the
    # workers yield the CPU to it (0 = the priority they were started with; 19 the lowest)
    worker_nice: int = Field(default=10, ge=0, le=19)

    # retention: the candidates of a finished run's old generations are thinned once the run
    # finished this many days ago (0: never), each generation keeping its summary (its row of
    # `generations`) and its best candidate, the last `retention_keep_generations` keeping
    # every candidate; `gaitlab admin thin` does it, and every worker's watchdog each
    # `retention_interval_s`
    retention_after_days: float = Field(default=0.0, ge=0)
    retention_keep_generations: int = Field(default=10, ge=0)
    retention_interval_s: float = Field(default=3600.0, gt=0)

    # watchdog
    watchdog_interval_s: float = 10.0
    stale_after_s: float = 120.0  # a RUNNING run with no progress for this long is re-driven
    # every worker beats this often (0: never); one silent for `worker_gone_after_s` is gone,
    # and a live worker re-dispatches the evaluations it held (backend/runs/liveness.py)
    heartbeat_interval_s: float = Field(default=1.0, ge=0)
    worker_gone_after_s: float = Field(default=6.0, gt=0)

    # webhooks (backend/webhooks): a delivery is tried this many times, waiting
    # webhook_retry_base_s · 2^(n-1) after the n-th failed attempt; each attempt waits at most
    # webhook_timeout_s for the receiver. Loopback, private, link-local and other non-public
    # addresses are refused as webhook URLs (at creation and at every delivery) unless
    # webhooks_allow_private is true (a lab's receiver on its own network, the tests)
    webhook_max_attempts: int = Field(default=6, ge=1, le=20)
    webhook_retry_base_s: float = Field(default=10.0, gt=0, le=3600)
    webhook_timeout_s: float = Field(default=10.0, gt=0, le=60)
    webhooks_allow_private: bool = False
    # webhooks one user may hold (0 = no cap); past it a 409
    max_webhooks_per_user: int = Field(default=20, ge=0)

    # events
    sse_poll_interval_s: float = 0.5  # database polling when no Redis wakes the listener
    sse_ping_interval_s: float = 15.0
    # open streams re-check their credential this often (and at once on a revocation notice)
    sse_credential_check_s: float = Field(default=2.0, gt=0, le=60)

    @field_validator("run_create_rate", "token_create_rate")
    @classmethod
    def _rate(cls, value: str) -> str:
        parse_rate(value)
        return value

    @property
    def run_create_limit(self) -> tuple[int, float] | None:
        return parse_rate(self.run_create_rate)

    @property
    def token_create_limit(self) -> tuple[int, float] | None:
        return parse_rate(self.token_create_rate)

    @model_validator(mode="after")
    def _defaults(self) -> Settings:
        if self.database_url is None:
            self.database_url = f"sqlite:///{(self.var_dir / 'gaitlab.sqlite').as_posix()}"
        if self.broker_url is None:
            self.broker_url = "filesystem://"
        if self.redis_url is None and self.broker_url.startswith(("redis://", "rediss://")):
            self.redis_url = self.broker_url
        return self

    @property
    def is_sqlite(self) -> bool:
        return str(self.database_url).startswith("sqlite")

    @property
    def broker_folder(self) -> Path:
        return (self.var_dir / "broker").resolve()

    @property
    def is_public_bind(self) -> bool:
        return self.host not in LOCAL_HOSTS

    def check_bind(self) -> None:
        """Refuse a public bind without deliberately configured auth."""
        if self.is_public_bind and not (self.admin_token or self.secret_key):
            raise ValueError(
                f"refusing to listen on {self.host}: set GAITLAB_ADMIN_TOKEN (or "
                "GAITLAB_SECRET_KEY) before binding a public address"
            )


@functools.cache
def get_settings() -> Settings:
    return Settings()
