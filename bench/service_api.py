"""API latency under 50 concurrent clients: listing runs, and reading a 5,000-generation history
downsampled. Starts uvicorn (one process) on a fresh database filled with 200 runs, one of them
with 5,000 generations, and prints p50 and p99 per request kind.

    python -m bench.service_api [--database sqlite|postgres] [--clients 50] [--requests 2000]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent


def fill(url: str, runs: int, generations: int) -> tuple[str, int]:
    from backend.auth import service as auth
    from backend.db import Database, upgrade
    from backend.models import Generation, Run

    upgrade(url)
    db = Database(url)
    rng = random.Random(1)
    with db.write() as session:
        token = str(auth.ensure_admin(session))
        admin_id = auth.authenticate(session, token).user.id  # type: ignore[union-attr]
        for i in range(runs):
            session.add(
                Run(
                    name=f"run {i}",
                    owner_id=admin_id,
                    preset="walk-1.25",
                    config={"preset": "walk-1.25"},
                    sim={},
                    seed=i,
                    code_version="bench",
                    state="COMPLETED",
                    max_generations=generations,
                    best_cost=rng.uniform(100, 1000),
                )
            )
        session.flush()
        long_run = session.get(Run, 1)
        long_run.generation = generations
    best = float("inf")
    rows = []
    for g in range(generations):
        cost = 1000.0 / (1 + g) + rng.uniform(0, 50)
        best = min(best, cost)
        rows.append(
            Generation(
                run_id=1,
                index=g,
                best_cost=cost,
                median_cost=cost * 1.5,
                worst_cost=cost * 3,
                best_index=0,
                run_best_cost=best,
                sigma=0.3,
                wall_time_s=1.0,
                worker="bench",
                best_breakdown={
                    k: cost / 7 for k in ("effort", "fall", "vel", "head", "headv", "torso", "foot")
                },
                best_metrics={
                    "distance_m": 12.0,
                    "mean_speed": 1.2,
                    "fall_time": None,
                    "steps": 18,
                    "stride_length_m": 1.3,
                    "stride_frequency_hz": 0.9,
                    "cost_of_transport": 3.5,
                    "peak_grf_bw": 1.2,
                    "duration_s": 10.0,
                },
            )
        )
    for start in range(0, len(rows), 1000):
        with db.write() as session:
            session.add_all(rows[start : start + 1000])
    db.dispose()
    return token, 1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def hammer(
    base: str, token: str, run_id: int, clients: int, requests: int, max_points: int
) -> dict[str, list[float]]:
    paths = {
        "list runs": "/api/runs?limit=50",
        "history (downsampled)": f"/api/runs/{run_id}/generations?max_points={max_points}",
    }
    latencies: dict[str, list[float]] = {k: [] for k in paths}
    kinds = list(paths)
    counter = iter(range(requests))
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(
        base_url=base, headers={"Authorization": f"Bearer {token}"}, limits=limits, timeout=60
    ) as client:

        async def one_client() -> None:
            for n in counter:
                kind = kinds[n % 2]
                start = time.perf_counter()
                response = await client.get(paths[kind])
                latencies[kind].append(time.perf_counter() - start)
                response.raise_for_status()

        await asyncio.gather(*(one_client() for _ in range(clients)))
    return latencies


def uvicorn_command(port: int, workers: int = 1) -> list[str]:
    """The API as the benchmarks run it: uvicorn on loopback, quiet, `workers` processes."""
    command = [sys.executable, "-m", "uvicorn", "--factory", "backend.app:create_app"]
    command += ["--host", "127.0.0.1", "--port", str(port)]
    command += ["--log-level", "warning", "--no-access-log"]
    return command + (["--workers", str(workers)] if workers > 1 else [])


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--database", choices=["sqlite", "postgres"], default="sqlite")
    p.add_argument("--clients", type=int, default=50)
    p.add_argument("--requests", type=int, default=2000)
    p.add_argument("--generations", type=int, default=5000)
    p.add_argument("--max-points", type=int, default=500)
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="gaitlab-api-bench-"))
    pg_name = None
    if args.database == "sqlite":
        url = f"sqlite:///{tmp / 'bench.sqlite'}"
    else:
        import psycopg

        pg_name = f"gaitlab_bench_{uuid.uuid4().hex[:8]}"
        with psycopg.connect("host=127.0.0.1 user=postgres dbname=postgres", autocommit=True) as c:
            c.execute(f'CREATE DATABASE "{pg_name}"')
        url = f"postgresql+psycopg://postgres@127.0.0.1:5432/{pg_name}"
    token, run_id = fill(url, 200, args.generations)
    port = free_port()
    env = {**os.environ, "GAITLAB_DATABASE_URL": url, "GAITLAB_VAR_DIR": str(tmp)}
    server = subprocess.Popen(
        uvicorn_command(port),
        cwd=ROOT,
        env=env,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(300):
            try:
                if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        asyncio.run(hammer(base, token, run_id, args.clients, 200, args.max_points))  # warm-up
        latencies = asyncio.run(
            hammer(base, token, run_id, args.clients, args.requests, args.max_points)
        )
    finally:
        server.terminate()
        server.wait(30)
        if pg_name:
            import psycopg

            with psycopg.connect(
                "host=127.0.0.1 user=postgres dbname=postgres", autocommit=True
            ) as c:
                c.execute(f'DROP DATABASE IF EXISTS "{pg_name}" WITH (FORCE)')
    print(
        f"{args.database}, {args.clients} concurrent clients, one uvicorn process, "
        f"history of {args.generations} generations downsampled to {args.max_points} points"
    )
    for kind, values in latencies.items():
        print(
            f"{kind:22s} n={len(values):5d}  p50 {1000 * statistics.median(values):7.1f} ms  "
            f"p99 {1000 * percentile(values, 0.99):7.1f} ms"
        )


if __name__ == "__main__":
    main()
