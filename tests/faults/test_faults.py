"""The fault suite: real workers, API, Redis and PostgreSQL, and the faults a deployment meets.

Each test breaks one part while small runs go on (a worker killed with SIGKILL, the broker
restarted empty, the API restarted under streaming clients, the database stopped, a queue
longer than the workers) and then checks what the database holds: every run finishes by
itself, and each has generations 0..N-1 exactly once, every candidate evaluated and counted
once. The runs are tiny (planar model, four candidates, a fraction of a second simulated); the
waits are for conditions, with deadlines generous enough for a loaded machine.
"""

from __future__ import annotations

import datetime as dt
import os
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
from sqlalchemy import func, select

from backend.client import Client, Event
from backend.models import Candidate, Generation, utcnow
from backend.settings import Settings
from catalogue import THREE_D_ONLY

from .conftest import SMALL, ServiceProcess, Stack, wait_for

pytest.importorskip("worker.optimize")
pytestmark = [pytest.mark.faults, pytest.mark.slow]

# longer than any test: a run re-driven within a test was re-driven by something else than
# the stale watchdog
STALE_NEVER_S = 3600.0
GONE_AFTER_S = Settings(_env_file=None).worker_gone_after_s  # the default, as deployed


class Watcher(threading.Thread):
    """A client following a run's event stream (reconnecting) on a thread of its own."""

    def __init__(self, client: Client, run_id: int):
        super().__init__(daemon=True)
        self.client = client
        self.run_id = run_id
        self.events: list[Event] = []
        self.error: BaseException | None = None
        self.start()

    def run(self) -> None:
        try:
            for event in self.client.events(self.run_id):
                self.events.append(event)
        except BaseException as exc:  # reported by `result`
            self.error = exc

    def generations(self) -> list[int]:
        return [e.data["generation"]["index"] for e in self.events if e.kind == "generation"]

    def result(self, timeout_s: float = 240.0) -> list[Event]:
        self.join(timeout_s)
        assert not self.is_alive(), f"the stream of run {self.run_id} did not end"
        assert self.error is None, f"the stream failed: {self.error!r}"
        return self.events


def check_stream(events: list[Event], generations: int) -> None:
    """Every generation exactly once and in order, event ids strictly increasing, then the end."""
    ids = [e.id for e in events]
    assert all(isinstance(i, int) for i in ids)
    assert ids == sorted(ids) and len(set(ids)) == len(ids), ids
    indices = [e.data["generation"]["index"] for e in events if e.kind == "generation"]
    assert indices == list(range(generations))
    states = [e.data["state"] for e in events if e.kind == "state"]
    assert states == ["RUNNING", "COMPLETED"]


def mid_generation(stack: Stack, run_id: int, popsize: int, at_least: int) -> bool:
    """A generation from `at_least` on is partly evaluated (some costs stored, not all)."""
    run = stack.run_row(run_id)
    assert run.state in {"QUEUED", "RUNNING"}, f"run {run_id} is {run.state} already"
    return run.generation >= at_least and 0 < stack.evaluated(run_id, run.generation) < popsize


def told_at_least(stack: Stack, run_id: int, count: int) -> bool:
    return len(stack.told(run_id)) >= count


def evaluators_since(stack: Stack, run_id: int, since: dt.datetime) -> set[int]:
    """The pids of the processes that stored the run's costs after `since`."""
    with stack.db.read() as session:
        workers = session.scalars(
            select(Candidate.worker).where(
                Candidate.run_id == run_id, Candidate.evaluated_at > since
            )
        ).all()
    return {int(str(w).rsplit(":", 1)[1]) for w in workers}


def held_by(stack: Stack, pid: int, run_id: int) -> list[int]:
    """The run's candidates without a cost that the worker of main process `pid` (killed: its
    claims stay) held."""
    with stack.db.read() as session:
        claims = session.execute(
            select(Candidate.index, Candidate.claimed_by).where(
                Candidate.run_id == run_id, Candidate.cost.is_(None)
            )
        ).all()
    return [i for i, holder in claims if holder and f":{pid}:" in holder]


@pytest.mark.parametrize("kind", ["production", "embedded"])
def test_worker_killed_mid_evaluation_run_goes_on_on_another_worker(
    make_stack: Callable[..., Stack], kind: str
) -> None:
    """kill -9 of a worker mid-generation: its run goes on on the other worker; then the killed
    worker, restarted, carries a second run alone after the other one is killed in turn. On
    both stacks, what the killed worker held is dispatched again once its heartbeat stops
    (GAITLAB_WORKER_GONE_AFTER_S), not when the run looks stale: the stale watchdog waits
    longer than the test lasts, and Redis gives an unacknowledged message back only after its
    visibility timeout (an hour); the filesystem broker never does."""
    generations, popsize = 8, 4
    stack = make_stack(stale_after_s=STALE_NEVER_S, embedded=kind == "embedded")
    _, (first, second) = stack.up(workers=2)
    client = stack.client()
    recoveries = []

    def kill_mid_generation(victim: ServiceProcess, survivor: ServiceProcess, run_id: int) -> None:
        wait_for(
            lambda: mid_generation(stack, run_id, popsize, 1),
            "a generation half evaluated",
            120,
            0.02,
        )
        killed, pid = victim.pids(), victim.pid
        generation = stack.run_row(run_id).generation
        victim.kill()
        killed_at, started = utcnow(), time.monotonic()
        assert stack.run_row(run_id).state == "RUNNING"
        held = held_by(stack, pid, run_id)
        # what the killed worker held is re-driven; the run goes on on the survivor alone
        wait_for(
            lambda: told_at_least(stack, run_id, generation + 1),
            "the generation in flight told after the kill",
        )
        recoveries.append((time.monotonic() - started, held))
        if held:  # re-dispatched once the killed worker was found gone
            assert [line for line in stack.recoveries() if f"run {run_id}: re-dispatched" in line]
        wait_for(lambda: told_at_least(stack, run_id, generation + 2), "progress after the kill")
        after = evaluators_since(stack, run_id, killed_at)
        assert after and not after & killed, (after, killed)
        assert after <= survivor.pids(), (after, survivor.pids())

    one = client.submit({**SMALL, "generations": generations, "duration": 0.5})["id"]
    kill_mid_generation(first, second, one)
    first.start(wait=False)  # restarted while the run goes on
    stack.wait_finished([one])
    stack.check_history(one, generations, popsize)

    first.wait_ready()
    two = client.submit({**SMALL, "generations": generations, "duration": 0.5})["id"]
    kill_mid_generation(second, first, two)
    stack.wait_finished([two])
    stack.check_history(two, generations, popsize)
    print(
        f"{kind}: the generation in flight was told "
        + ", ".join(f"{s:.1f} s ({len(h)} candidates held)" for s, h in recoveries)
        + f" after its worker was killed (gone after {GONE_AFTER_S:g} s without a heartbeat)"
    )
    assert stack.watchdog_actions() == []  # the stale watchdog never acted


@pytest.mark.parametrize("bodies", ["planar", "planar-3D"])
def test_worker_killed_at_a_stage_boundary_run_goes_on_in_the_right_stage(
    make_stack: Callable[..., Stack], bodies: str
) -> None:
    """kill -9 of the only worker while the last generation of a stage is half evaluated (its
    tell, which starts the next stage, never ran), and again just after the run entered the
    next stage: restarted, the worker finds the killed one gone (no heartbeat) and re-drives
    the run, which completes with every generation once and in its stage, the stage entered
    once, the streams whole. (The stale watchdog waits longer than the test.) `planar-3D`: the
    stage boundary is from the planar model to the 3D one (the run's preset's)."""
    stack = make_stack(stale_after_s=STALE_NEVER_S)
    _, (worker,) = stack.up(workers=1, concurrency=2)
    client = stack.client()
    body = {
        **SMALL,
        "stagnation_generations": 1000,
        "stages": [
            {"name": "first", "duration": 0.5, "generations": 2},
            {"name": "second", "objective": "paced", "popsize": 6, "sigma0": 0.1, "generations": 2},
        ],
    }
    if bodies == "planar-3D":
        body["preset"] = "walk-1.25"
        body["stages"][0]["planar"] = True
    run_id = client.submit(body)["id"]
    watcher = Watcher(client, run_id)
    wait_for(
        lambda: stack.run_row(run_id).generation == 1 and 0 < stack.evaluated(run_id, 1) < 4,
        "stage 0's last generation half evaluated",
        120,
        0.02,
    )
    worker.kill()
    assert stack.run_row(run_id).stage == 0
    worker.start()
    wait_for(lambda: stack.run_row(run_id).stage == 1, "the run in stage 1", 120, 0.02)
    worker.kill()
    worker.start()
    stack.wait_finished([run_id])
    run = stack.run_row(run_id)
    assert (run.state, run.stage, run.stage_starts, run.evaluations) == ("COMPLETED", 1, [0, 2], 20)
    with stack.db.read() as session:
        rows = session.execute(
            select(Generation.index, Generation.stage)
            .where(Generation.run_id == run_id)
            .order_by(Generation.index)
        ).all()
        sizes = session.execute(
            select(Candidate.generation, func.count(Candidate.cost))
            .where(Candidate.run_id == run_id)
            .group_by(Candidate.generation)
            .order_by(Candidate.generation)
        ).all()
        names = session.execute(
            select(Candidate.generation, Candidate.values).where(Candidate.run_id == run_id)
        ).all()
    assert [tuple(r) for r in rows] == [(0, 0), (1, 0), (2, 1), (3, 1)]
    assert [tuple(r) for r in sizes] == [(0, 4), (1, 4), (2, 6), (3, 6)]
    # each stage's candidates on its own body (the 3D model's parameters after the boundary)
    for generation, values in names:
        assert bool(THREE_D_ONLY & set(values)) == (bodies == "planar-3D" and generation >= 2)
    events = watcher.result()
    check_stream(events, 4)
    assert [(e.data["stage"], e.data["generation"]) for e in events if e.kind == "stage"] == [
        (1, 2)
    ]
    assert len([line for line in stack.recoveries() if f"run {run_id}: re-dispatched" in line]) == 2
    assert stack.watchdog_actions() == []


def test_broker_restart_mid_run(stack: Stack) -> None:
    """Redis goes down for 5 s and comes back empty: queued and unacknowledged messages are
    gone, and what the workers publish meanwhile fails."""
    generations, popsize = 8, 4
    stack.up(workers=1, concurrency=2)
    run_id = stack.client().submit({**SMALL, "generations": generations})["id"]
    watcher = Watcher(stack.client(), run_id)
    wait_for(
        lambda: mid_generation(stack, run_id, popsize, 1), "a generation half evaluated", 120, 0.02
    )
    stack.redis.restart(down_s=5.0)  # down for a while: publishing fails meanwhile too
    stack.wait_finished([run_id])
    stack.check_history(run_id, generations, popsize)
    check_stream(watcher.result(), generations)
    # the API and the worker are connected again: a new run goes through by its own messages
    second = stack.client().submit({**SMALL, "generations": 2})["id"]
    stack.wait_finished([second])
    stack.check_history(second, 2, popsize)
    assert not [line for line in stack.watchdog_actions() if f"run {second} " in line]


def test_api_restart_under_streaming_clients(make_stack: Callable[..., Stack]) -> None:
    """The API restarts (cleanly, then after kill -9) while clients stream a run's events; they
    reconnect with Last-Event-ID and see every generation exactly once, in order, including
    those told while the API was down. (The worker is frozen while the API starts again only
    so that the run cannot end before the clients are back; it is never frozen while down.)"""
    generations, popsize = 20, 4
    stack = make_stack(stale_after_s=60)  # no lost work here: the freezes are not stalls
    api, (worker,) = stack.up(workers=1)
    run_id = stack.client().submit({**SMALL, "generations": generations})["id"]
    watchers = [Watcher(stack.client(), run_id) for _ in range(3)]

    def streamed(count: int) -> bool:
        return all(len(w.generations()) >= count for w in watchers)

    def down_while_the_run_goes_on(stop: Callable[[], None]) -> None:
        stop()
        # a clean shutdown must not wait for the streamed run to end
        assert stack.run_row(run_id).state == "RUNNING", "the API stopped only when the run ended"
        told = len(stack.told(run_id))
        wait_for(
            lambda: mid_generation(stack, run_id, popsize, told + 1),
            "a generation told while the API is down",
            interval_s=0.02,
        )
        worker.freeze()
        try:
            told = len(stack.told(run_id))
            assert told < generations, "the run ended before the API came back"
            api.start()
            wait_for(lambda: streamed(told), "the clients to catch up after the restart")
        finally:
            worker.thaw()

    wait_for(lambda: streamed(1), "the clients to see a generation")
    down_while_the_run_goes_on(api.stop)  # SIGTERM: a clean shutdown with the streams open
    down_while_the_run_goes_on(api.kill)  # a crash
    for watcher in watchers:
        check_stream(watcher.result(), generations)
    stack.check_history(run_id, generations, popsize)


def test_database_outage_mid_run(make_stack: Callable[..., Stack]) -> None:
    """PostgreSQL stops for 10 s (clients disconnected); the run goes on by itself afterwards:
    the tasks that met the outage are retried, and no work waits for the watchdog (it would
    act only after a minute without progress)."""
    generations, popsize = 8, 4
    stack = make_stack(stale_after_s=60)
    stack.up(workers=1, concurrency=2)
    run_id = stack.client().submit({**SMALL, "generations": generations})["id"]
    watcher = Watcher(stack.client(), run_id)
    wait_for(
        lambda: mid_generation(stack, run_id, popsize, 1), "a generation half evaluated", 120, 0.02
    )
    stack.db.dispose()
    stack.postgres.stop()
    time.sleep(10.0)  # the outage itself
    stack.postgres.start()
    stack.wait_finished([run_id])
    stack.check_history(run_id, generations, popsize)
    check_stream(watcher.result(), generations)
    assert stack.watchdog_actions() == []


def test_many_queued_runs_on_two_workers(stack: Stack) -> None:
    """Twenty runs queued before any worker is up, then two workers: the backlog outlasts the
    watchdog's staleness many times over (it re-drives waiting runs), and still every run
    finishes with each generation exactly once."""
    runs, generations, popsize = 20, 3, 4
    stack.start_api()
    client = stack.client()
    run_ids = [
        client.submit({**SMALL, "generations": generations, "seed": i})["id"] for i in range(runs)
    ]
    stack.start_workers(2)
    stack.wait_finished(run_ids, timeout_s=300)
    for run_id in run_ids:
        stack.check_history(run_id, generations, popsize)
    states: dict[str, Any] = {r["id"]: r["state"] for r in client.runs(limit=100)["items"]}
    assert set(states) == set(run_ids) and set(states.values()) == {"COMPLETED"}


def test_watchdog_gives_its_claim_back_while_the_broker_is_away(
    make_stack: Callable[..., Stack],
) -> None:
    """A stale run met while Redis is down: the watchdog cannot send what the run needs, so it
    gives its claim back and its next pass (not one a staleness period later) re-drives the run
    once Redis is back. The watchdog runs here, in-process, on the stack's settings."""
    from backend.settings import Settings
    from worker import runner

    stack = make_stack(stale_after_s=5)
    stack.start_api()
    run_id = stack.client().submit({**SMALL, "generations": 2})["id"]  # no worker yet: QUEUED
    runner._state.clear()
    runner._state["settings"] = Settings(
        _env_file=None,
        var_dir=stack.tmp / "var",
        database_url=stack.database_url,
        broker_url=stack.redis.url,
        queue=stack.queue,
        stale_after_s=5,
    )
    try:
        stack.redis.stop()
        acted = wait_for(runner.watchdog_pass, "the run to become stale", 60, 0.5)
        assert acted == [(run_id, "start not sent")]
        assert stack.run_row(run_id).watchdog_at is None  # the claim was given back
        stack.redis.start()
        assert runner.watchdog_pass() == [(run_id, "start sent")]
        assert stack.run_row(run_id).watchdog_at is not None
    finally:
        if "db" in runner._state:
            runner._state["db"].dispose()
        runner._state.clear()
    stack.worker()
    stack.wait_finished([run_id])
    stack.check_history(run_id, 2, 4)


def pool_processes(worker: ServiceProcess) -> set[int]:
    """The worker's pool processes (its process group, less the worker's main process)."""
    return worker.pids() - {worker.pid}


def test_pool_processes_killed_one_at_a_time_are_replaced_and_take_work(
    make_stack: Callable[..., Stack],
) -> None:
    """kill -9 of single pool processes, one after another, from the moment the worker is
    ready (when its watchdog thread starts and first opens the database): every replacement
    the pool forks takes work within seconds (none hangs on a lock inherited from the parent),
    the run completes with its history intact, and the worker then stops cleanly."""
    kills = 8
    stack = make_stack(stale_after_s=5, env={"GAITLAB_WATCHDOG_INTERVAL_S": "0.5"})
    stack.start_api()
    run_id = stack.client().submit({**SMALL, "generations": 200, "duration": 0.3})["id"]
    (worker,) = stack.start_workers(1, concurrency=2)
    seen = set(pool_processes(worker))
    assert len(seen) == 2, seen
    latencies = []
    for _ in range(kills):
        victim = min(pool_processes(worker))
        os.kill(victim, signal.SIGKILL)
        killed_at, started = utcnow(), time.monotonic()

        def replacement_took_work(
            seen: set[int] = seen, since: dt.datetime = killed_at
        ) -> set[int]:
            fresh = pool_processes(worker) - seen
            return fresh & evaluators_since(stack, run_id, since) if fresh else set()

        try:
            took = wait_for(replacement_took_work, "the replacement to take work", 60, 0.05)
        except AssertionError as exc:
            raise AssertionError(f"{exc}; pool {pool_processes(worker)}\n{stack.logs()}") from None
        latencies.append(time.monotonic() - started)
        seen |= pool_processes(worker) | took
    print(f"replacement took work after {', '.join(f'{s:.1f}' for s in latencies)} s")
    assert max(latencies) < 30, latencies
    stack.client().cancel(run_id)
    stack.wait_finished([run_id])
    assert stack.run_row(run_id).state == "CANCELLED"
    told = stack.told(run_id)
    assert told == sorted(set(told)) == list(range(len(told)))  # none lost or told twice
    worker.stop()  # a warm shutdown, within its deadline: no pool slot hangs it


def test_revocation_closes_live_streams(stack: Stack) -> None:
    """A share link and an API token revoked while their event streams follow a live run: each
    stream ends within seconds (the run goes on), and reopening it gets 401."""
    import httpx

    stack.up(workers=1)
    client = stack.client()
    run_id = client.submit({**SMALL, "generations": 200, "duration": 0.3})["id"]
    share = client.share(run_id)
    admin = {"Authorization": f"Bearer {stack.token}"}
    laptop = httpx.post(f"{stack.api_url}/api/tokens", json={"name": "laptop"}, headers=admin)
    laptop.raise_for_status()
    wait_for(lambda: told_at_least(stack, run_id, 1), "a generation told", 120)

    def revoke_share() -> None:
        httpx.delete(f"{stack.api_url}/api/shares/{share['id']}", headers=admin).raise_for_status()

    def revoke_token() -> None:
        token_id = laptop.json()["id"]
        httpx.delete(f"{stack.api_url}/api/tokens/{token_id}", headers=admin).raise_for_status()

    closes = []
    for secret, revoke in [(share["token"], revoke_share), (laptop.json()["token"], revoke_token)]:
        url = f"{stack.api_url}/api/runs/{run_id}/events"
        headers = {"Authorization": f"Bearer {secret}"}
        revoked_at = None
        with httpx.stream("GET", url, headers=headers, timeout=60) as response:
            assert response.status_code == 200
            for line in response.iter_lines():
                if line.startswith("id: ") and revoked_at is None:
                    revoke()
                    revoked_at = time.monotonic()
        assert revoked_at is not None
        closes.append(time.monotonic() - revoked_at)
        assert httpx.get(url, headers=headers, timeout=10).status_code == 401
    print(f"streams closed {', '.join(f'{s:.2f}' for s in closes)} s after the revocation")
    assert max(closes) < 5, closes
    assert stack.run_row(run_id).state == "RUNNING"
    client.cancel(run_id)
    stack.wait_finished([run_id])
