"""Evaluations per second through the service's Celery pipeline against the local process pool.

One run measures the three ways of evaluating the same candidates (same preset, seed and
CMA-ES settings give the same populations) with the same number of processes on this machine:

- pool:       the local process pool (`ProcessPoolEvaluator`), the reference;
- embedded:   the service on its embedded default, SQLite and the filesystem broker;
- production: the service on PostgreSQL (a throwaway database on 127.0.0.1:5432) and Redis
              (127.0.0.1:6379, a queue of its own), skipped when either is not running.

The first generation of each is warm-up (compiling the simulation) and is not timed: the rate
is the evaluations of generations 1..N-1 over the time from generation 0's tell to the last
evaluation. The service's workers run at the pool's priority (GAITLAB_WORKER_NICE=0) and keep
every other setting at its default. Alongside each rate: the mean rollout time of a candidate
and how busy the processes were (the rollouts' total time over processes × window), which
say where a stack loses (slower rollouts, or processes waiting for work). The stacks
alternate, repeated, so that a busy machine slows each alike; the medians are compared.

    python -m bench.service_throughput [--stacks pool,embedded,production] [--workers 2]
        [--popsize 8] [--generations 11] [--duration 3] [--repeats 2]
        [--controller walk-1.25-rev5-knee --sigma0 0.05]

From the preset's initial values (the default) the population falls within about a second,
so a rollout is short and each generation's fixed costs weigh the most; `--controller` starts
every stack from a library controller instead (on its model revision, a re-tune's σ₀), whose
candidates walk the whole rollout, as a user's re-tune does.
    python -m bench.service_throughput --scale 1,2,4 [--stacks …]

`--scale` prints each stack's evaluations per second with 1, 2 and 4 worker processes (the
service: that many workers of one pool process each, as on as many machines) and the speed-up
over one.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

# one BLAS thread per process, as the workers have (worker/celery_app.py): the tells of the
# pool's driver run on the same footing
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from sqlalchemy import select  # noqa: E402

from catalogue import is_terminal  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STACKS = ("pool", "embedded", "production")
PG_ADMIN = "host=127.0.0.1 user=postgres dbname=postgres connect_timeout=3"
REDIS_URL = "redis://127.0.0.1:6379/0"


@dataclass
class Measure:
    rate: float  # evaluations per second
    rollout_s: float  # mean wall time of one candidate's rollout
    busy: float  # rollout time over processes × window


def pool_rate(args: argparse.Namespace, workers: int) -> Measure:
    from worker.optimize import Optimization, OptimizerSettings
    from worker.optimize.evaluators import ProcessPoolEvaluator
    from worker.sim import PRESETS, param_space

    config = PRESETS[args.preset].config.replace(duration=args.duration)
    start = None
    if args.controller:
        from worker.optimize.library import load_controller, validate_controller

        controller = load_controller(args.controller)
        config = validate_controller(controller).replace(duration=args.duration)
        start = controller.values
    settings = OptimizerSettings(
        popsize=args.popsize,
        sigma0=args.sigma0,
        seed=args.seed,
        max_generations=args.generations,
        stagnation_generations=None,
    )
    opt = Optimization.create(config, settings, start, space=param_space(config))
    rollouts: list[float] = []
    with ProcessPoolEvaluator(workers=workers) as evaluator:
        evaluator.start(config)
        opt.step(evaluator)  # warm-up
        start = time.perf_counter()
        for _ in range(args.generations - 1):
            rollouts += [e.wall_time_s for e in opt.step(evaluator)]
        elapsed = time.perf_counter() - start
    return Measure(
        len(rollouts) / elapsed, statistics.mean(rollouts), sum(rollouts) / elapsed / workers
    )


def _pg_available() -> bool:
    try:
        import psycopg

        with psycopg.connect(PG_ADMIN):
            return True
    except Exception:
        return False


def _redis_available() -> bool:
    try:
        import redis

        return bool(redis.Redis.from_url(REDIS_URL, socket_timeout=2).ping())
    except Exception:
        return False


@contextlib.contextmanager
def _database(stack: str, tmp: Path) -> Iterator[str]:
    """The stack's database URL: a SQLite file, or a PostgreSQL database dropped afterwards."""
    if stack == "embedded":
        yield f"sqlite:///{tmp / 'bench.sqlite'}"
        return
    import psycopg

    name = f"gaitlab_bench_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(PG_ADMIN, autocommit=True) as connection:
        connection.execute(f'CREATE DATABASE "{name}"')
    try:
        yield f"postgresql+psycopg://postgres@127.0.0.1:5432/{name}"
    finally:
        with psycopg.connect(PG_ADMIN, autocommit=True) as connection:
            connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def service_rate(args: argparse.Namespace, stack: str, workers: int, processes: int) -> Measure:
    """The service on `stack` with `workers` Celery workers of `processes` pool processes."""
    from backend.auth import service as auth
    from backend.cli import worker_command
    from backend.db import database_for, upgrade
    from backend.models import Candidate, Generation, Run, User
    from backend.queue import TaskQueue
    from backend.runs.schemas import RunCreate
    from backend.runs.service import RunService
    from backend.settings import Settings

    tmp = Path(tempfile.mkdtemp(prefix="gaitlab-bench-"))
    broker = "filesystem://" if stack == "embedded" else REDIS_URL
    queue = f"bench-{uuid.uuid4().hex[:8]}"
    with _database(stack, tmp) as url:
        env = {
            **os.environ,
            "GAITLAB_VAR_DIR": str(tmp),
            "GAITLAB_DATABASE_URL": url,
            "GAITLAB_BROKER_URL": broker,
            "GAITLAB_QUEUE": queue,
            "GAITLAB_DEPLOYMENT": queue,
            "GAITLAB_WORKER_NICE": "0",  # the pool's processes run at the normal priority
        }
        settings = Settings(
            _env_file=None,
            var_dir=tmp,
            database_url=url,
            broker_url=broker,
            queue=queue,
            deployment=queue,
        )
        upgrade(url)
        db = database_for(settings)
        with db.write() as session:
            auth.ensure_admin(session)
        logs, procs = [], []
        try:
            for number in range(workers):
                logs.append((tmp / f"worker-{number}.log").open("wb"))
                procs.append(
                    subprocess.Popen(
                        worker_command(
                            settings, processes, name=f"{queue}-{number}@%h", queue=queue
                        ),
                        cwd=ROOT,
                        env=env,
                        stdout=logs[-1],
                        stderr=subprocess.STDOUT,
                    )
                )
            with db.read() as session:
                admin = session.scalar(select(User).where(User.name == "admin"))
            run = RunService(db, TaskQueue(settings)).create(
                admin,
                RunCreate(
                    **_start(args),
                    duration=args.duration,
                    popsize=args.popsize,
                    sigma0=args.sigma0,
                    seed=args.seed,
                    generations=args.generations,
                    stagnation_generations=100_000,
                ),
            )
            while True:
                with db.read() as session:
                    state = session.get(Run, run.id).state
                if is_terminal(state):
                    break
                time.sleep(0.2)
            with db.read() as session:
                told = list(
                    session.scalars(
                        select(Generation.created_at)
                        .where(Generation.run_id == run.id)
                        .order_by(Generation.index)
                    )
                )
                timed = session.execute(
                    select(Candidate.evaluated_at, Candidate.wall_time_s).where(
                        Candidate.run_id == run.id, Candidate.generation >= 1
                    )
                ).all()
        finally:
            for proc in procs:
                proc.terminate()
            for proc in procs:
                proc.wait(60)
            for log in logs:
                log.close()
            db.dispose()
            if stack == "production":
                import redis

                redis.Redis.from_url(REDIS_URL).delete(queue)
    if state != "COMPLETED" or len(told) != args.generations:
        raise SystemExit(f"the {stack} run ended {state} after {len(told)} generations ({tmp})")
    elapsed = (max(t for t, _ in timed) - told[0]).total_seconds()
    rollouts = [float(w or 0.0) for _, w in timed]
    total = workers * processes
    return Measure(len(timed) / elapsed, statistics.mean(rollouts), sum(rollouts) / elapsed / total)


def _start(args: argparse.Namespace) -> dict:
    """The run's start: the preset, or the library controller (its preset and model)."""
    if not args.controller:
        return {"preset": args.preset}
    from catalogue.controllers import model_of
    from worker.optimize.library import load_controller

    meta = load_controller(args.controller).metadata
    return {
        "preset": meta["preset"],
        "model": model_of(meta),
        "warm_start": {"controller": args.controller},
    }


def measure(args: argparse.Namespace, stack: str, processes: int, *, spread: bool) -> Measure:
    """`processes` processes: the pool's, or the service's (`spread`: one worker each)."""
    if stack == "pool":
        return pool_rate(args, processes)
    if spread:
        return service_rate(args, stack, processes, 1)
    return service_rate(args, stack, 1, processes)


def available(stacks: list[str]) -> list[str]:
    if "production" in stacks and not (_pg_available() and _redis_available()):
        print("production skipped: PostgreSQL on 127.0.0.1:5432 or Redis on 127.0.0.1:6379 is away")
        stacks = [s for s in stacks if s != "production"]
    return stacks


def compare(args: argparse.Namespace, stacks: list[str]) -> None:
    runs: dict[str, list[Measure]] = {s: [] for s in stacks}
    for _ in range(args.repeats):  # alternate, so that a busy machine slows each alike
        for stack in stacks:
            runs[stack].append(measure(args, stack, args.workers, spread=False))
    rates = {s: statistics.median(m.rate for m in runs[s]) for s in stacks}
    print(
        f"{args.workers} processes, popsize {args.popsize}, {args.generations - 1} timed "
        f"generations of {args.duration:g} s rollouts ({args.controller or args.preset}, "
        f"sigma0 {args.sigma0:g})"
    )
    for stack in stacks:
        m = runs[stack]
        print(
            f"{stack:<11} {rates[stack]:7.2f} evaluations/s   "
            f"rollout {statistics.median(x.rollout_s for x in m) * 1000:5.0f} ms   "
            f"busy {statistics.median(x.busy for x in m):4.0%}   "
            f"runs: {', '.join(f'{x.rate:.2f}' for x in m)}"
        )
    if "pool" in rates:
        for stack in stacks:
            if stack != "pool":
                print(f"ratio {stack} / pool: {rates[stack] / rates['pool']:.3f}  (target >= 0.9)")


def scale(args: argparse.Namespace, stacks: list[str], counts: list[int]) -> None:
    print(
        f"evaluations/s against worker processes (service: one worker of one process each), "
        f"popsize {args.popsize}, {args.generations - 1} timed generations, on "
        f"{os.cpu_count()} CPUs"
    )
    print(f"{'processes':<11}" + "".join(f"{n:>16}" for n in counts))
    for stack in stacks:
        rates = [
            statistics.median(
                measure(args, stack, n, spread=True).rate for _ in range(args.repeats)
            )
            for n in counts
        ]
        cells = "".join(f"{r:8.2f} ({r / rates[0]:4.2f}x)" for r in rates)
        print(f"{stack:<11}{cells}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stacks", default=",".join(STACKS), help="of " + ", ".join(STACKS))
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes")
    p.add_argument("--scale", default=None, help="process counts, e.g. 1,2,4")
    p.add_argument("--popsize", type=int, default=8)
    p.add_argument("--generations", type=int, default=11)
    p.add_argument("--duration", type=float, default=3.0)
    p.add_argument("--preset", default="walk-1.25")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--controller", default=None, help="start from this library controller")
    p.add_argument("--sigma0", type=float, default=0.3, help="CMA-ES initial step size")
    p.add_argument("--repeats", type=int, default=2, help="alternating runs of each stack")
    args = p.parse_args()
    stacks = [s.strip() for s in args.stacks.split(",") if s.strip()]
    unknown = set(stacks) - set(STACKS)
    if unknown:
        p.error(f"--stacks: unknown {', '.join(sorted(unknown))}")
    stacks = available(stacks)
    if args.scale:
        scale(args, stacks, [int(n) for n in args.scale.split(",")])
    else:
        compare(args, stacks)


if __name__ == "__main__":
    main()
