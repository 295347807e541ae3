"""The service under load: SSE watchers and polling clients while real workers optimize.

Starts the whole stack on loopback: a throwaway PostgreSQL database on 127.0.0.1:5432 and the
Redis broker on 127.0.0.1:6379 (or, with --embedded, SQLite and the filesystem broker), the API
as a uvicorn subprocess and two Celery workers, each optimizing for real. The database is first
filled with 200 finished runs, one of them with a 5,000-generation history. Then, for a minute
(after `--warmup` seconds that are reported apart), `--watchers` clients follow the live runs' event streams (a tenth of them drop their
connection once and resume with Last-Event-ID) and `--pollers` clients poll the read API as the
dashboard does (each one request per `--poll-interval` seconds, on average). At the end the runs
are cancelled, which ends every stream, and the bench reports:

- p50/p95/p99 latency of each read endpoint (and any non-2xx answer);
- every watcher's events against the events persisted: all delivered, in order, no duplicates;
- the time from a generation event's commit (the row's created_at, stamped in the committing
  transaction) to its delivery to each watcher that was live when it was written;
- the API processes' peak RSS, and the machine's load average before and after.

    python -m bench.load [--embedded] [--watchers 200] [--pollers 50] [--duration 60]
        [--api-workers 1] [--workers 2] [--json results.json]

Exit status 1 when an event was lost, duplicated or out of order.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import random
import statistics
import subprocess
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from backend.client import aread_events
from bench.service_api import fill, free_port, uvicorn_command
from catalogue import is_terminal

ROOT = Path(__file__).resolve().parent.parent
PG_ADMIN = "host=127.0.0.1 user=postgres dbname=postgres"
REDIS = "redis://127.0.0.1:6379/0"


# --------------------------------------------------------------------------- measurements
def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


@dataclass
class Watcher:
    run_id: int
    reconnect_after_s: float | None
    seqs: list[int] = field(default_factory=list)
    received_at: dict[int, float] = field(default_factory=dict)  # seq -> wall clock
    connected_at: float = 0.0
    connections: int = 0
    error: str | None = None
    ended: bool = False


@dataclass
class Poll:
    latencies: dict[str, list[float]] = field(default_factory=dict)
    failures: dict[str, int] = field(default_factory=dict)
    slowest: list[tuple[float, float, str]] = field(default_factory=list)  # (s, at, endpoint)
    measuring: bool = False  # False during the warm-up
    warmup: list[float] = field(default_factory=list)


async def watch(
    client: httpx.AsyncClient, w: Watcher, live_generation: dict[int, int], stop: asyncio.Event
) -> None:
    """Follow one run's stream to its terminal event; reconnect once if told to."""
    last: int | None = None
    w.connected_at = time.time()
    while not w.ended and not stop.is_set():
        headers = {"Last-Event-ID": str(last)} if last is not None else {}
        w.connections += 1
        drop_at = (
            time.monotonic() + w.reconnect_after_s
            if w.reconnect_after_s is not None and w.connections == 1
            else None
        )
        try:
            async with client.stream(
                "GET", f"/api/runs/{w.run_id}/events", headers=headers
            ) as response:
                if response.status_code != 200:
                    w.error = f"HTTP {response.status_code}"
                    return
                async for event in aread_events(response):
                    if event.id is not None:
                        w.seqs.append(event.id)
                        w.received_at[event.id] = time.time()
                        last = event.id
                        if event.kind == "generation":
                            index = event.data["generation"]["index"]
                            live_generation[w.run_id] = max(live_generation.get(w.run_id, 0), index)
                        w.ended = w.ended or event.terminal
                    if drop_at is not None and time.monotonic() >= drop_at:
                        break  # drop the connection; resume with Last-Event-ID
                else:  # the server ended the stream (a terminal event, or none will come)
                    w.ended = True
        except (httpx.HTTPError, OSError) as exc:
            w.error = f"{type(exc).__name__}: {exc}"
            await asyncio.sleep(0.5)


async def poll(
    client: httpx.AsyncClient,
    paths: list[tuple[str, Any]],
    interval_s: float,
    stop: asyncio.Event,
    out: Poll,
    rng: random.Random,
) -> None:
    n = rng.randrange(len(paths))
    await asyncio.sleep(rng.uniform(0, interval_s))
    while not stop.is_set():
        name, path = paths[n % len(paths)]
        n += 1
        url = path() if callable(path) else path
        start = time.perf_counter()
        try:
            response = await client.get(url)
            await response.aread()
            ok = response.status_code < 400
        except httpx.HTTPError:
            ok = False
        took = time.perf_counter() - start
        if not out.measuring:
            out.warmup.append(took)
        else:
            out.latencies.setdefault(name, []).append(took)
            out.slowest.append((took, time.time(), name))
            if len(out.slowest) > 200:
                out.slowest = sorted(out.slowest, reverse=True)[:20]
            if not ok:
                out.failures[name] = out.failures.get(name, 0) + 1
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), rng.uniform(0.5, 1.5) * interval_s)


# --------------------------------------------------------------------------- processes
def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            found.append(int(entry.name))
    return found


def _status_kb(pid: int, key: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


class RssSampler:
    """Peak resident memory of the API: its process and its uvicorn worker processes."""

    def __init__(self, pid: int):
        self.pid = pid
        self.peak_kb: dict[int, int] = {}

    def sample(self) -> None:
        for pid in [self.pid, *_children(self.pid)]:
            hwm = _status_kb(pid, "VmHWM")
            self.peak_kb[pid] = max(self.peak_kb.get(pid, 0), hwm)

    @property
    def total_mb(self) -> float:
        return sum(self.peak_kb.values()) / 1024

    @property
    def largest_mb(self) -> float:
        return max(self.peak_kb.values(), default=0) / 1024


@dataclass
class Stack:
    tmp: Path
    url: str
    broker: str
    queue: str
    env: dict[str, str]
    pg_name: str | None = None
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)
    logs: list[Any] = field(default_factory=list)

    def spawn(self, command: list[str], log_name: str) -> subprocess.Popen[bytes]:
        log = (self.tmp / log_name).open("wb")
        self.logs.append(log)
        proc = subprocess.Popen(command, cwd=ROOT, env=self.env, stdout=log, stderr=log)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        for log in self.logs:
            log.close()
        if self.pg_name:
            import psycopg

            with psycopg.connect(PG_ADMIN, autocommit=True) as c:
                c.execute(f'DROP DATABASE IF EXISTS "{self.pg_name}" WITH (FORCE)')


def make_stack(args: argparse.Namespace) -> Stack:
    tmp = Path(tempfile.mkdtemp(prefix="gaitlab-load-"))
    queue = f"load-{uuid.uuid4().hex[:8]}"
    pg_name = None
    if args.embedded:
        url, broker = f"sqlite:///{tmp / 'load.sqlite'}", "filesystem://"
    else:
        import psycopg

        pg_name = f"gaitlab_load_{uuid.uuid4().hex[:8]}"
        with psycopg.connect(PG_ADMIN, autocommit=True) as c:
            c.execute(f'CREATE DATABASE "{pg_name}"')
        url, broker = f"postgresql+psycopg://postgres@127.0.0.1:5432/{pg_name}", REDIS
    env = {
        **os.environ,
        "GAITLAB_VAR_DIR": str(tmp / "var"),
        "GAITLAB_DATABASE_URL": url,
        "GAITLAB_BROKER_URL": broker,
        "GAITLAB_QUEUE": queue,
        "GAITLAB_BROKER_POLLING_INTERVAL_S": "0.05",
        "GAITLAB_RECORD_EVERY_S": "10",
    }
    if args.worker_nice is not None:
        env["GAITLAB_WORKER_NICE"] = str(args.worker_nice)
    return Stack(tmp=tmp, url=url, broker=broker, queue=queue, env=env, pg_name=pg_name)


def persisted_events(url: str, run_ids: list[int]) -> dict[int, list[tuple[int, str, float]]]:
    """Each run's events up to its terminal state event (what its stream delivers)."""
    from sqlalchemy import select

    from backend.db import Database
    from backend.models import Event

    db = Database(url)
    try:
        with db.read() as session:
            rows = session.execute(
                select(Event.run_id, Event.seq, Event.kind, Event.created_at, Event.payload)
                .where(Event.run_id.in_(run_ids))
                .order_by(Event.run_id, Event.seq)
            ).all()
    finally:
        db.dispose()
    out: dict[int, list[tuple[int, str, float]]] = {rid: [] for rid in run_ids}
    ended: set[int] = set()
    for run_id, seq, kind, created, payload in rows:
        if run_id in ended:  # after the terminal state (a late recording): streams end before
            continue
        out[run_id].append((seq, kind, created.timestamp()))
        if kind == "state" and is_terminal(payload.get("state")):
            ended.add(run_id)
    return out


# --------------------------------------------------------------------------- the scenario
async def scenario(args: argparse.Namespace, base: str, token: str, history_run: int) -> dict:
    headers = {"Authorization": f"Bearer {token}"}
    rng = random.Random(args.seed)
    timeout = httpx.Timeout(60.0, read=None)
    watch_limits = httpx.Limits(max_connections=args.watchers + 10, max_keepalive_connections=0)
    poll_limits = httpx.Limits(
        max_connections=args.pollers + 10, max_keepalive_connections=args.pollers + 10
    )
    async with (
        httpx.AsyncClient(base_url=base, headers=headers, timeout=timeout, limits=poll_limits) as c,
        httpx.AsyncClient(
            base_url=base, headers=headers, timeout=timeout, limits=watch_limits
        ) as sse,
    ):
        live: list[int] = []
        for i in range(args.runs):
            body = {
                "preset": args.preset,
                "name": f"load {i}",
                "duration": args.sim_duration,
                "popsize": args.popsize,
                "generations": 100_000,
                "stagnation_generations": 100_000,
                "seed": 100 + i,
            }
            response = await c.post("/api/runs", json=body)
            response.raise_for_status()
            live.append(response.json()["id"])
        live_generation: dict[int, int] = {}
        stop_watch, stop_poll = asyncio.Event(), asyncio.Event()
        watchers = [
            Watcher(
                run_id=live[i % len(live)],
                reconnect_after_s=(
                    rng.uniform(0.2, 0.8) * args.duration
                    if rng.random() < args.reconnect_fraction
                    else None
                ),
            )
            for i in range(args.watchers)
        ]

        def candidates_path() -> str:
            rid = rng.choice(live)
            return f"/api/runs/{rid}/generations/{live_generation.get(rid, 0)}/candidates"

        paths: list[tuple[str, Any]] = [
            ("GET /runs?limit=50", "/api/runs?limit=50"),
            ("GET /runs/{id}", lambda: f"/api/runs/{rng.choice(live)}"),
            (
                "GET /runs/{id}/generations (5,000, max_points=500)",
                f"/api/runs/{history_run}/generations?max_points=500",
            ),
            (
                "GET /runs/{id}/generations (live)",
                lambda: f"/api/runs/{rng.choice(live)}/generations",
            ),
            ("GET /runs/{id}/generations/{g}/candidates", candidates_path),
            ("GET /runs/{id}/recordings", lambda: f"/api/runs/{rng.choice(live)}/recordings"),
        ]
        polls = Poll()
        watch_tasks = [
            asyncio.create_task(watch(sse, w, live_generation, stop_watch)) for w in watchers
        ]
        await asyncio.sleep(1.0)  # the streams open (and replay) before the polling starts
        poll_tasks = [
            asyncio.create_task(
                poll(c, paths, args.poll_interval, stop_poll, polls, random.Random(args.seed + k))
            )
            for k in range(args.pollers)
        ]
        await asyncio.sleep(args.warmup)  # streams opening, pools filling, caches empty
        polls.measuring = True
        await asyncio.sleep(args.duration)
        stop_poll.set()
        await asyncio.gather(*poll_tasks)
        for rid in live:
            (await c.post(f"/api/runs/{rid}/cancel")).raise_for_status()
        done, pending = await asyncio.wait(watch_tasks, timeout=args.drain_timeout)
        stop_watch.set()
        for task in pending:
            task.cancel()
        await asyncio.gather(*pending, return_exceptions=True)
    return {"live": live, "watchers": watchers, "polls": polls, "unfinished": len(pending)}


def check_delivery(
    watchers: list[Watcher], persisted: dict[int, list[tuple[int, str, float]]]
) -> dict[str, Any]:
    complete = in_order = no_dupes = 0
    problems: list[str] = []
    lag: list[float] = []
    delivered = 0
    for n, w in enumerate(watchers):
        expected = [seq for seq, _, _ in persisted[w.run_id]]
        delivered += len(w.seqs)
        ok_dupes = len(set(w.seqs)) == len(w.seqs)
        ok_order = all(a < b for a, b in zip(w.seqs, w.seqs[1:], strict=False))
        ok_all = sorted(set(w.seqs)) == expected
        no_dupes += ok_dupes
        in_order += ok_order
        complete += ok_all and ok_dupes and ok_order
        if not (ok_all and ok_dupes and ok_order) and len(problems) < 5:
            missing = sorted(set(expected) - set(w.seqs))[:10]
            problems.append(
                f"watcher {n} (run {w.run_id}): got {len(w.seqs)} of {len(expected)}, "
                f"missing {missing}, duplicates {not ok_dupes}, out of order {not ok_order}, "
                f"error {w.error}"
            )
        for seq, kind, created in persisted[w.run_id]:
            if kind == "generation" and seq in w.received_at and created > w.connected_at:
                lag.append(w.received_at[seq] - created)
    return {
        "complete": complete,
        "in_order": in_order,
        "no_duplicates": no_dupes,
        "delivered": delivered,
        "problems": problems,
        "lag": lag,
    }


def run_bench(args: argparse.Namespace) -> dict[str, Any]:
    from backend.cli import worker_command

    stack = make_stack(args)
    load_before = os.getloadavg()
    try:
        t0 = time.perf_counter()
        token, history_run = fill(stack.url, args.background_runs, args.history)
        fill_s = time.perf_counter() - t0
        port = free_port()
        api = stack.spawn(uvicorn_command(port, args.api_workers), "api.log")
        from backend.settings import Settings

        settings = Settings(
            _env_file=None, database_url=stack.url, broker_url=stack.broker, queue=stack.queue
        )
        for i in range(args.workers):
            stack.spawn(
                worker_command(settings, 1, name=f"w{i}-{stack.queue}@%h", queue=stack.queue),
                f"worker-{i}.log",
            )
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 600
        for i in range(args.workers):  # compiled and consuming before the clock starts
            log = stack.tmp / f"worker-{i}.log"
            while " ready." not in log.read_text(errors="replace"):
                if time.monotonic() > deadline:
                    raise SystemExit(f"worker {i} did not start; see {log}")
                time.sleep(0.5)
        for _ in range(600):
            try:
                if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        else:
            raise SystemExit(f"the API did not start; see {stack.tmp / 'api.log'}")
        sampler = RssSampler(api.pid)
        sampling = True

        def sample_loop() -> None:
            while sampling:
                sampler.sample()
                time.sleep(0.5)

        import threading

        thread = threading.Thread(target=sample_loop, daemon=True)
        thread.start()
        profiler = None
        if args.profile:  # py-spy (pip install py-spy) samples the API during the load
            profiler = subprocess.Popen(
                [
                    "py-spy",
                    "record",
                    "--pid",
                    str(api.pid),
                    "--subprocesses",
                    "--rate",
                    "50",
                    "--duration",
                    str(int(args.warmup + args.duration) + 2),
                    "--format",
                    "raw",
                    "--output",
                    str(args.profile),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        started, load_clock = time.perf_counter(), time.time()
        outcome = asyncio.run(scenario(args, base, token, history_run))
        if profiler is not None:
            profiler.wait(60)
        elapsed = time.perf_counter() - started
        sampling = False
        thread.join()
        sampler.sample()
        load_after = os.getloadavg()
        persisted = persisted_events(stack.url, outcome["live"])
        delivery = check_delivery(outcome["watchers"], persisted)
    finally:
        stack.close()
    generations = {
        rid: sum(1 for _, kind, _ in rows if kind == "generation")
        for rid, rows in persisted.items()
    }
    polls: Poll = outcome["polls"]
    return {
        "mode": "embedded (SQLite, filesystem broker)"
        if args.embedded
        else "production (PostgreSQL, Redis)",
        "args": vars(args),
        "fill_s": fill_s,
        "elapsed_s": elapsed,
        "load_before": load_before,
        "load_after": load_after,
        "cpus": os.cpu_count(),
        "endpoints": {
            name: {
                "n": len(values),
                "failures": polls.failures.get(name, 0),
                "p50_ms": 1000 * statistics.median(values),
                "p95_ms": 1000 * percentile(values, 0.95),
                "p99_ms": 1000 * percentile(values, 0.99),
                "max_ms": 1000 * max(values),
            }
            for name, values in polls.latencies.items()
        },
        "slowest": [
            (round(1000 * took, 1), round(at - load_clock, 2), name)
            for took, at, name in sorted(polls.slowest, reverse=True)[:20]
        ],
        "warmup_ms": {
            "n": len(polls.warmup),
            "p50": 1000 * percentile(polls.warmup, 0.5),
            "p99": 1000 * percentile(polls.warmup, 0.99),
            "max": 1000 * max(polls.warmup, default=float("nan")),
        },
        "all_reads_p99_ms": 1000
        * percentile([v for values in polls.latencies.values() for v in values], 0.99),
        "events_persisted": {str(rid): len(rows) for rid, rows in persisted.items()},
        "generations": {str(rid): n for rid, n in generations.items()},
        "watchers": len(outcome["watchers"]),
        "reconnected": sum(1 for w in outcome["watchers"] if w.connections > 1),
        "unfinished_watchers": outcome["unfinished"],
        "watcher_errors": sum(1 for w in outcome["watchers"] if w.error),
        "delivery": {k: v for k, v in delivery.items() if k != "lag"},
        "expected_deliveries": sum(len(persisted[w.run_id]) for w in outcome["watchers"]),
        "lag_ms": {
            "n": len(delivery["lag"]),
            "p50": 1000 * percentile(delivery["lag"], 0.5),
            "p99": 1000 * percentile(delivery["lag"], 0.99),
            "max": 1000 * max(delivery["lag"], default=float("nan")),
        },
        "api_peak_rss_mb": sampler.total_mb,
        "api_processes": len(sampler.peak_kb),
        "logs": str(stack.tmp),
    }


def report(r: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=120)
    a = r["args"]
    console.print(
        f"[bold]{r['mode']}[/]: {a['watchers']} SSE watchers on {a['runs']} live runs, "
        f"{a['pollers']} pollers (one request per {a['poll_interval']:g} s each), "
        f"{a['workers']} Celery workers, {a['api_workers']} uvicorn process(es), "
        f"{r['elapsed_s']:.0f} s"
    )
    la, lb = r["load_before"], r["load_after"]
    console.print(
        f"load average before {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, "
        f"after {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f} ({r['cpus']} CPUs)"
    )
    table = Table(title="read API latency (target p99 < 200 ms)")
    for col in ("endpoint", "n", "non-2xx", "p50 ms", "p95 ms", "p99 ms", "max ms"):
        table.add_column(col, justify="left" if col == "endpoint" else "right")
    for name, e in r["endpoints"].items():
        table.add_row(
            name,
            str(e["n"]),
            str(e["failures"]),
            f"{e['p50_ms']:.1f}",
            f"{e['p95_ms']:.1f}",
            f"[{'green' if e['p99_ms'] < 200 else 'red'}]{e['p99_ms']:.1f}[/]",
            f"{e['max_ms']:.1f}",
        )
    console.print(table)
    w = r["warmup_ms"]
    console.print(
        f"not in the table: the first {a['warmup']:g} s of polling (streams opening, pools "
        f"filling), n={w['n']}, p50 {w['p50']:.1f} ms, p99 {w['p99']:.1f} ms, max {w['max']:.1f} ms"
    )
    d = r["delivery"]
    ok = d["complete"] == r["watchers"] and r["unfinished_watchers"] == 0
    events = Table(title="event delivery")
    events.add_column("measure")
    events.add_column("value", justify="right")
    events.add_row(
        "events persisted per live run", ", ".join(map(str, r["events_persisted"].values()))
    )
    events.add_row("generations told per live run", ", ".join(map(str, r["generations"].values())))
    events.add_row("events delivered / expected", f"{d['delivered']} / {r['expected_deliveries']}")
    events.add_row(
        "watchers with every event, in order, once",
        f"[{'green' if ok else 'red'}]{d['complete']} / {r['watchers']}[/]",
    )
    events.add_row("watchers that resumed with Last-Event-ID", str(r["reconnected"]))
    events.add_row(
        "watchers unfinished / with errors", f"{r['unfinished_watchers']} / {r['watcher_errors']}"
    )
    lag = r["lag_ms"]
    events.add_row(
        "commit → delivery, generation events",
        f"p50 {lag['p50']:.1f} ms, p99 {lag['p99']:.1f} ms, max {lag['max']:.1f} ms (n={lag['n']})",
    )
    events.add_row(
        "API peak RSS", f"{r['api_peak_rss_mb']:.0f} MB ({r['api_processes']} process(es))"
    )
    console.print(events)
    for problem in d["problems"]:
        console.print(f"[red]{problem}[/]")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--embedded", action="store_true", help="SQLite and the filesystem broker")
    p.add_argument("--watchers", type=int, default=200)
    p.add_argument("--pollers", type=int, default=50)
    p.add_argument(
        "--poll-interval", type=float, default=1.0, help="seconds between a client's requests"
    )
    p.add_argument("--duration", type=float, default=60.0, help="seconds of measured load")
    p.add_argument("--warmup", type=float, default=5.0, help="seconds of load not measured")
    p.add_argument("--drain-timeout", type=float, default=60.0)
    p.add_argument("--workers", type=int, default=2, help="Celery worker processes")
    p.add_argument("--worker-nice", type=int, default=None, help="GAITLAB_WORKER_NICE for them")
    p.add_argument("--api-workers", type=int, default=1, help="uvicorn processes")
    p.add_argument("--runs", type=int, default=4, help="live runs the watchers follow")
    p.add_argument("--preset", default="planar-walk-1.25")
    p.add_argument("--sim-duration", type=float, default=3.0)
    p.add_argument("--popsize", type=int, default=8)
    p.add_argument("--background-runs", type=int, default=200)
    p.add_argument("--history", type=int, default=5000, help="generations of the long history")
    p.add_argument("--reconnect-fraction", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", type=Path, help="also write the results here")
    p.add_argument("--profile", type=Path, help="py-spy's collapsed stacks of the API, here")
    args = p.parse_args()
    args.watchers = max(1, min(args.watchers, 2000))
    args.pollers = max(0, min(args.pollers, 500))
    args.duration = max(1.0, min(args.duration, 600.0))
    result = run_bench(args)
    report(result)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2, default=str))
    d = result["delivery"]
    if d["complete"] != result["watchers"] or result["unfinished_watchers"]:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
