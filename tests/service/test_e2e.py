"""End to end: real Celery workers (subprocesses, not eager mode) run small optimizations.

- the embedded default (SQLite + kombu's filesystem broker): a run to completion with every
  generation persisted and streamed in order; a worker SIGKILLed mid-generation and restarted,
  after which the run completes with no generation missing or duplicated;
- production (PostgreSQL + Redis): a run to completion, then pause, resume and cancel.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.app import create_app
from backend.auth import service as auth
from backend.cli import worker_command
from backend.client import Client
from backend.db import Database, database_for, upgrade
from backend.models import Candidate, Run
from backend.settings import Settings
from tests.history import assert_complete_history, told

from .conftest import PG_SERVER, create_pg_database, drop_pg_database, postgres_available

pytest.importorskip("worker.optimize")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
RUN = {"preset": "planar-walk-1.25", "duration": 0.5, "popsize": 4, "sigma0": 0.3, "seed": 3}


def wait_for(predicate: Callable[[], Any], what: str, timeout_s: float = 240.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


class Stack:
    """A database, a broker, the API (in-process) and a worker subprocess on them."""

    def __init__(self, tmp: Path, database_url: str, broker_url: str, stale_after_s: float = 5):
        self.queue = f"test-{uuid.uuid4().hex[:8]}"
        self.env = {
            **os.environ,
            "GAITLAB_VAR_DIR": str(tmp / "var"),
            "GAITLAB_DATABASE_URL": database_url,
            "GAITLAB_BROKER_URL": broker_url,
            "GAITLAB_QUEUE": self.queue,
            "GAITLAB_WATCHDOG_INTERVAL_S": "1",
            "GAITLAB_STALE_AFTER_S": str(stale_after_s),
            "GAITLAB_EVAL_CHUNK_SIZE": "1",
            "GAITLAB_BROKER_POLLING_INTERVAL_S": "0.05",
            "GAITLAB_VISIBILITY_TIMEOUT_S": "3600",
        }
        self.settings = Settings(
            _env_file=None,
            var_dir=tmp / "var",
            database_url=database_url,
            broker_url=broker_url,
            queue=self.queue,
            sse_poll_interval_s=0.1,
        )
        upgrade(database_url)
        self.db: Database = database_for(self.settings)
        with self.db.write() as session:
            self.token = str(auth.ensure_admin(session))
        self.http = TestClient(create_app(self.settings, self.db)).__enter__()
        self.api = Client("", self.token, http=self.http)
        self.worker: subprocess.Popen[bytes] | None = None
        self.log = tmp / "worker.log"

    def start_worker(self) -> None:
        command = worker_command(
            self.settings, 2, "prefork", f"{self.queue}-{time.monotonic_ns()}@%h", queue=self.queue
        )
        with self.log.open("ab") as log:
            self.worker = subprocess.Popen(
                command,
                cwd=ROOT,
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own process group: killpg reaches the pool too
            )

    def kill_worker(self) -> None:
        if self.worker is not None and self.worker.poll() is None:
            os.killpg(self.worker.pid, signal.SIGKILL)
            self.worker.wait(30)
        self.worker = None

    def stop_worker(self) -> None:
        if self.worker is not None and self.worker.poll() is None:
            self.worker.terminate()  # warm shutdown: the parent stops its pool
            try:
                self.worker.wait(30)
            except subprocess.TimeoutExpired:
                self.kill_worker()
        self.worker = None

    def close(self) -> None:
        self.stop_worker()
        self.http.__exit__(None, None, None)
        self.db.dispose()

    def run_row(self, run_id: int) -> Run:
        with self.db.read() as session:
            return session.get(Run, run_id)

    def told(self, run_id: int) -> list[int]:
        return told(self.db, run_id)

    def settled(self, run_id: int) -> bool:
        """Every stored candidate is evaluated and every generation of them told."""
        with self.db.read() as session:
            unevaluated = session.scalar(
                select(func.count()).where(Candidate.run_id == run_id, Candidate.cost.is_(None))
            )
            generations = session.scalar(
                select(func.count(func.distinct(Candidate.generation))).where(
                    Candidate.run_id == run_id
                )
            )
        return unevaluated == 0 and generations == len(self.told(run_id))

    def check_complete_history(self, run_id: int, generations: int, popsize: int) -> None:
        assert_complete_history(self.db, run_id, generations, popsize)


def check_stream(events: list[Any], generations: int) -> None:
    ids = [e.id for e in events]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    indices = [e.data["generation"]["index"] for e in events if e.kind == "generation"]
    assert indices == list(range(generations))
    states = [e.data["state"] for e in events if e.kind == "state"]
    assert states[0] == "RUNNING" and states[-1] == "COMPLETED"


@pytest.fixture(scope="module")
def embedded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    tmp = tmp_path_factory.mktemp("embedded")
    stack = Stack(tmp, f"sqlite:///{tmp / 'gaitlab.sqlite'}", "filesystem://")
    stack.start_worker()
    yield stack
    stack.close()


@pytest.fixture(scope="module")
def production(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    import redis

    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    try:
        redis.Redis.from_url("redis://127.0.0.1:6379/0").ping()
    except redis.RedisError:
        pytest.skip("Redis is not running on 127.0.0.1:6379")
    name = create_pg_database()
    stack = Stack(
        tmp_path_factory.mktemp("production"), PG_SERVER + name, "redis://127.0.0.1:6379/0"
    )
    stack.start_worker()
    yield stack
    stack.close()
    redis.Redis.from_url("redis://127.0.0.1:6379/0").delete(stack.queue)
    drop_pg_database(name)


def test_embedded_run_completes_and_streams_every_generation(embedded: Stack) -> None:
    run = embedded.api.submit({**RUN, "generations": 3})
    events = list(embedded.api.events(run["id"]))  # ends with the terminal state
    check_stream(events, 3)
    final = embedded.api.run(run["id"])
    assert final["state"] == "COMPLETED" and final["stop_reason"] == "max_generations"
    assert final["has_model"] and "<mujoco" in embedded.api.model(run["id"])
    embedded.check_complete_history(run["id"], 3, 4)
    history = embedded.api.generations(run["id"])["items"]
    assert [g["index"] for g in history] == [0, 1, 2]
    assert not any("progress" in g["best_breakdown"] for g in history)  # the paper's objective
    assert final["best_cost"] == pytest.approx(min(g["best_cost"] for g in history))
    best = embedded.api.best(run["id"])
    assert best["cost"] == final["best_cost"] and best["values"]
    best_index = min(range(3), key=lambda i: history[i]["best_cost"])
    assert final["best_generation"] == best_index == best["generation"]
    # the best gait is recorded with its trajectories and gait-cycle averages, before the
    # terminal state event: the stream delivered its recording event
    assert ("recording", best_index) in [(e.kind, e.data.get("generation")) for e in events]
    assert best_index in [r["generation"] for r in embedded.api.recordings(run["id"])]
    recording = embedded.api.recording(run["id"], best_index)
    assert recording["trajectories"]["time"] and "left" in recording["gait_cycle"]
    assert recording["generation"] == best_index
    assert recording["cost"] == pytest.approx(final["best_cost"])  # the same rollout, recorded


def test_worker_killed_mid_generation_loses_nothing(embedded: Stack) -> None:
    generations, popsize = 5, 6
    run = embedded.api.submit(
        {**RUN, "generations": generations, "popsize": popsize, "duration": 2.0}
    )
    run_id = run["id"]

    def mid_generation() -> bool:
        row = embedded.run_row(run_id)
        if row.generation < 1:
            return False
        with embedded.db.read() as session:
            done = session.scalar(
                select(func.count(Candidate.cost)).where(
                    Candidate.run_id == run_id, Candidate.generation == row.generation
                )
            )
        return 0 < (done or 0) < popsize

    wait_for(mid_generation, "a generation half evaluated")
    embedded.kill_worker()
    stalled = embedded.run_row(run_id)
    assert stalled.state == "RUNNING" and stalled.generation < generations
    embedded.start_worker()
    events = list(embedded.api.events(run_id))
    check_stream(events, generations)
    assert embedded.api.run(run_id)["state"] == "COMPLETED"
    embedded.check_complete_history(run_id, generations, popsize)


def test_production_run_completes_on_postgres_and_redis(production: Stack) -> None:
    run = production.api.submit({**RUN, "generations": 3})
    events = list(production.api.events(run["id"]))
    check_stream(events, 3)
    production.check_complete_history(run["id"], 3, 4)


def test_pause_resume_cancel(production: Stack) -> None:
    api = production.api
    run_id = api.submit({**RUN, "generations": 200, "stagnation_generations": 1000})["id"]
    # past the pruning of the first checkpoints (resuming must not mistake it for a new run)
    wait_for(lambda: len(production.told(run_id)) >= 3, "three generations")
    assert api.pause(run_id)["state"] == "PAUSED"
    # the generation in flight may still be told; then nothing moves
    wait_for(lambda: production.settled(run_id), "the generation in flight to be told")
    paused_at = len(production.told(run_id))
    time.sleep(2.0)
    assert len(production.told(run_id)) == paused_at
    assert api.run(run_id)["state"] == "PAUSED"
    assert api.resume(run_id)["state"] == "RUNNING"
    wait_for(lambda: len(production.told(run_id)) >= paused_at + 2, "progress after resume")
    # CANCELLING while a worker records the best, then CANCELLED
    assert api.cancel(run_id)["state"] in ("CANCELLING", "CANCELLED")
    wait_for(lambda: api.run(run_id)["state"] == "CANCELLED", "the cancel to end")
    time.sleep(1.0)
    settled = len(production.told(run_id))
    time.sleep(2.0)
    assert len(production.told(run_id)) == settled
    told = production.told(run_id)
    assert told == list(range(len(told)))
    events = list(api.events(run_id))
    states = [e.data["state"] for e in events if e.kind == "state"]
    assert states == ["RUNNING", "PAUSED", "RUNNING", "CANCELLING", "CANCELLED"]
    # the best is recorded before the terminal event, and the stream delivers it
    best = api.run(run_id)["best_generation"]
    assert [e.data["generation"] for e in events if e.kind == "recording"][-1] == best
    assert events[-1].terminal


def test_a_paced_run_from_a_library_controller_optimizes_the_paced_objective(
    embedded: Stack,
) -> None:
    run = embedded.api.submit(
        {
            **RUN,
            "generations": 1,
            "objective": "paced",
            "warm_start": {"controller": "planar-walk-1.25"},
        }
    )
    wait_for(lambda: embedded.run_row(run["id"]).state == "COMPLETED", "the paced run to finish")
    assert embedded.api.run(run["id"])["sim"]["objective"] == "paced"
    with embedded.db.read() as session:
        rows = session.scalars(select(Candidate).where(Candidate.run_id == run["id"])).all()
    # the paced objective adds its progress term to the paper's; the paper's has none
    assert len(rows) == 4 and all("progress" in (c.breakdown or {}) for c in rows), rows
    assert all(c.cost == pytest.approx(sum(c.breakdown.values())) for c in rows)
