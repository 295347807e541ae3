"""Evaluations per second through the service's Celery pipeline against the local process pool.

Both evaluate the same candidates (same preset, seed and CMA-ES settings give the same
populations) with the same number of processes on this machine. The first generation of each
is warm-up (compiling the simulation) and is not timed. Prints both rates and their ratio.

    python -m bench.service_throughput [--broker filesystem|redis] [--workers 2]
        [--popsize 8] [--generations 6] [--duration 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

from sqlalchemy import select

from catalogue import is_terminal

ROOT = Path(__file__).resolve().parent.parent


def pool_rate(args: argparse.Namespace) -> float:
    from worker.optimize import Optimization, OptimizerSettings
    from worker.optimize.evaluators import ProcessPoolEvaluator
    from worker.sim import PRESETS, param_space

    config = PRESETS[args.preset].config.replace(duration=args.duration)
    settings = OptimizerSettings(
        popsize=args.popsize,
        sigma0=0.3,
        seed=args.seed,
        max_generations=args.generations,
        stagnation_generations=None,
    )
    opt = Optimization.create(config, settings, space=param_space(config))
    with ProcessPoolEvaluator(workers=args.workers) as evaluator:
        evaluator.start(config)
        opt.step(evaluator)  # warm-up
        start = time.perf_counter()
        for _ in range(args.generations - 1):
            opt.step(evaluator)
        elapsed = time.perf_counter() - start
    return (args.generations - 1) * args.popsize / elapsed


def celery_rate(args: argparse.Namespace) -> float:
    from backend.auth import service as auth
    from backend.cli import worker_command
    from backend.db import database_for, upgrade
    from backend.models import Generation, Run, User
    from backend.queue import TaskQueue
    from backend.runs.schemas import RunCreate
    from backend.runs.service import RunService
    from backend.settings import Settings

    tmp = Path(tempfile.mkdtemp(prefix="gaitlab-bench-"))
    broker = "filesystem://" if args.broker == "filesystem" else "redis://127.0.0.1:6379/0"
    queue = f"bench-{uuid.uuid4().hex[:8]}"
    url = f"sqlite:///{tmp / 'bench.sqlite'}"
    env = {
        **os.environ,
        "GAITLAB_VAR_DIR": str(tmp),
        "GAITLAB_DATABASE_URL": url,
        "GAITLAB_BROKER_URL": broker,
        "GAITLAB_QUEUE": queue,
        "GAITLAB_BROKER_POLLING_INTERVAL_S": "0.05",
    }
    settings = Settings(
        _env_file=None, var_dir=tmp, database_url=url, broker_url=broker, queue=queue
    )
    upgrade(url)
    db = database_for(settings)
    with db.write() as session:
        auth.ensure_admin(session)
    log = (tmp / "worker.log").open("wb")
    worker = subprocess.Popen(
        worker_command(settings, args.workers, name=f"{queue}@%h", queue=queue),
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        with db.read() as session:
            admin = session.scalar(select(User).where(User.name == "admin"))
        run = RunService(db, TaskQueue(settings)).create(
            admin,
            RunCreate(
                preset=args.preset,
                duration=args.duration,
                popsize=args.popsize,
                sigma0=0.3,
                seed=args.seed,
                generations=args.generations,
                stagnation_generations=100_000,
            ),
        )
        while True:
            with db.read() as session:
                state = session.get(Run, run.id).state
                times = list(
                    session.scalars(
                        select(Generation.created_at)
                        .where(Generation.run_id == run.id)
                        .order_by(Generation.index)
                    )
                )
            if is_terminal(state):
                break
            time.sleep(0.2)
        if state != "COMPLETED" or len(times) != args.generations:
            raise SystemExit(f"the benchmark run ended {state} after {len(times)} generations")
        elapsed = (times[-1] - times[0]).total_seconds()
        return (args.generations - 1) * args.popsize / elapsed
    finally:
        worker.terminate()
        worker.wait(60)
        log.close()
        db.dispose()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--broker", choices=["filesystem", "redis"], default="filesystem")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--popsize", type=int, default=8)
    p.add_argument("--generations", type=int, default=6)
    p.add_argument("--duration", type=float, default=3.0)
    p.add_argument("--preset", default="walk-1.25")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--repeats", type=int, default=2, help="alternating pool and celery runs")
    args = p.parse_args()
    pools, celeries = [], []
    for _ in range(args.repeats):  # alternate, so that a busy machine slows both alike
        pools.append(pool_rate(args))
        celeries.append(celery_rate(args))
    pool, celery = statistics.median(pools), statistics.median(celeries)
    print(
        f"process pool        {pool:8.2f} evaluations/s  ({args.workers} processes) "
        f"runs: {', '.join(f'{r:.2f}' for r in pools)}"
    )
    print(
        f"celery ({args.broker}) {celery:8.2f} evaluations/s  ({args.workers} pool processes) "
        f"runs: {', '.join(f'{r:.2f}' for r in celeries)}"
    )
    print(f"ratio celery / pool: {celery / pool:.3f}  (target >= 0.9)")


if __name__ == "__main__":
    main()
