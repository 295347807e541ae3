"""How long the service takes to discover a walk: the discover-walk template, one run per seed.

    python -m bench.discovery [--seeds 1,2,3] [--stack embedded|pool] [--budget-scale F]
        [--workers N] [--template discover-walk]

`embedded` (the default) submits the template through the API (in this process) on the
embedded default stack: SQLite, the filesystem broker and a real `gaitlab worker` process, as
the service's end-to-end tests start one. `pool` runs the same stages with no service: this
process drives CMA-ES stage by stage (each from the previous stage's best, handed on by
parameter name as a run's stages are) and a local process pool evaluates, as the curriculum
does; the two give the service's cost against the bare optimizer.

Prints, per seed: the wall time to the first generation whose best is a 20 s walk that passes
the gait library's 20 s check (no fall over a rollout of at least 20 s, the speed over its last
half within 0.1 m/s of the target, on the run's own body), the total wall time, and the final
best re-simulated for 20 s with recording on: the 20 s check and the human-like criteria
(worker/sim/humanlike.py `criteria`, as `python -m bench.gaits` prints them). A full run is long
(the template's 710 generations, tens of minutes a seed on a few cores); `--budget-scale F`
multiplies every stage's generations (at least one each) for a short try: it exercises the
whole path, and says nothing of what the full budget finds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: the check of a generation's stored best (the service's own: its `run.criteria_met` notice)
CHECK_S = 20.0


@dataclass
class Outcome:
    seed: int
    state: str
    generations: int
    total_s: float
    first_walk: tuple[int, int, float] | None  # (generation, stage, wall s since submission)
    values: dict[str, float]
    config: Any  # the last stage's SimConfig
    stages: list[str] = field(default_factory=list)
    run_id: int | None = None


def scaled_stages(template: Any, scale: float) -> list[dict[str, Any]]:
    """The template's stages with every stage's generations times `scale` (at least one)."""
    return [
        {**stage, "generations": max(1, round(int(stage["generations"]) * scale))}
        for stage in template.stages
    ]


def request(template_name: str, seed: int, scale: float) -> dict[str, Any]:
    """The submission: the template, and its stages rescaled when the budget is."""
    from catalogue import TEMPLATES

    body: dict[str, Any] = {
        "template": template_name,
        "seed": seed,
        "name": f"{template_name} seed {seed}",
    }
    if scale != 1.0:
        body["stages"] = scaled_stages(TEMPLATES[template_name], scale)
    return body


def first_walk(
    rows: list[tuple[int, int, dict[str, Any], float]], stages: list[dict[str, Any]], planar: bool
) -> tuple[int, int, float] | None:
    """The first (generation, stage, wall s) whose best passes the 20 s check on the run's
    body (`rows`: generation, stage, best metrics, wall s since submission, in order)."""
    from backend.webhooks.notices import criteria

    for generation, stage, metrics, wall in rows:
        own = stages[stage]
        if bool(own["planar"]) != planar:  # a planar stage of a 3D run is not the run's walk
            continue
        if criteria(metrics or {}, float(own["target_speed"])) is not None:
            return generation, stage, wall
    return None


# ---------------------------------------------------------------------- the embedded stack
class Embedded:
    """SQLite, the filesystem broker, the API in this process and one worker process."""

    def __init__(self, workers: int):
        from fastapi.testclient import TestClient

        from backend.app import create_app
        from backend.auth import service as auth
        from backend.cli import worker_command
        from backend.client import Client
        from backend.db import database_for, upgrade
        from backend.settings import Settings

        self.tmp = Path(tempfile.mkdtemp(prefix="gaitlab-discovery-"))
        queue = f"bench-{uuid.uuid4().hex[:8]}"
        url = f"sqlite:///{self.tmp / 'gaitlab.sqlite'}"
        env = {
            **os.environ,
            "GAITLAB_VAR_DIR": str(self.tmp / "var"),
            "GAITLAB_DATABASE_URL": url,
            "GAITLAB_BROKER_URL": "filesystem://",
            "GAITLAB_QUEUE": queue,
        }
        self.settings = Settings(
            _env_file=None,
            var_dir=self.tmp / "var",
            database_url=url,
            broker_url="filesystem://",
            queue=queue,
        )
        upgrade(url)
        self.db = database_for(self.settings)
        with self.db.write() as session:
            token = str(auth.ensure_admin(session))
        self.http = TestClient(create_app(self.settings, self.db)).__enter__()
        self.api = Client("", token, http=self.http)
        self.log_path = self.tmp / "worker.log"
        self._log = self.log_path.open("wb")
        self.worker = subprocess.Popen(
            worker_command(self.settings, workers, name=f"{queue}@%h", queue=queue),
            cwd=ROOT,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def close(self) -> None:
        self.worker.terminate()  # a warm shutdown: the worker stops its pool
        try:
            self.worker.wait(60)
        except subprocess.TimeoutExpired:
            self.worker.kill()
            self.worker.wait(30)
        self._log.close()
        self.http.__exit__(None, None, None)
        self.db.dispose()

    def discover(self, template_name: str, seed: int, scale: float) -> Outcome:
        from sqlalchemy import select

        from backend.models import Generation, Run
        from catalogue import is_terminal, run_stages
        from worker.runsetup import run_setup

        run = self.api.submit(request(template_name, seed, scale))
        run_id = int(run["id"])
        t0, entered = time.monotonic(), -1
        while True:
            time.sleep(1.0)
            run = self.api.run(run_id)
            if run["stage"] != entered:  # a line as each stage begins
                entered = run["stage"]
                stage = run["stages"][entered]
                print(
                    f"  seed {seed}: run {run_id} in stage {entered + 1}/{len(run['stages'])} "
                    f"({stage['name']}) at generation {run['progress']['generation']}, "
                    f"{time.monotonic() - t0:.0f} s",
                    flush=True,
                )
            if is_terminal(run["state"]):
                break
            if self.worker.poll() is not None:
                raise SystemExit(f"the worker exited; its log: {self.log_path}")
        with self.db.read() as session:
            row = session.get(Run, run_id)
            assert row is not None
            config = dict(row.config)
            created, finished = row.created_at, row.finished_at or row.updated_at
            values = dict(row.best_values or {})
            generations = list(
                session.execute(
                    select(
                        Generation.index,
                        Generation.stage,
                        Generation.best_metrics,
                        Generation.created_at,
                    )
                    .where(Generation.run_id == run_id)
                    .order_by(Generation.index)
                )
            )
        stages = run_stages(config)
        rows = [
            (int(g), int(s), dict(m or {}), (at - created).total_seconds())
            for g, s, m, at in generations
        ]
        setup = run_setup(config)
        return Outcome(
            seed=seed,
            state=str(run["state"]),
            generations=len(rows),
            total_s=(finished - created).total_seconds(),
            first_walk=first_walk(rows, stages, bool(config["planar"])),
            values=values,
            config=setup.stage(setup.last_stage).config,
            stages=[s["name"] for s in stages],
            run_id=run_id,
        )


# ---------------------------------------------------------------------- no service
class Pool:
    """The same stages with no service: CMA-ES in this process, a local process pool."""

    def __init__(self, workers: int):
        from worker.optimize.evaluators import ProcessPoolEvaluator

        self.evaluator = ProcessPoolEvaluator(workers)
        self.evaluator.__enter__()

    def close(self) -> None:
        self.evaluator.__exit__(None, None, None)

    def discover(self, template_name: str, seed: int, scale: float) -> Outcome:
        from backend.runs.service import resolve_config
        from worker.optimize import Optimization
        from worker.optimize.space import carry_over
        from worker.runner import stage_stop
        from worker.runsetup import run_setup

        resolved = resolve_config(request(template_name, seed, scale))
        config = resolved.model_dump(mode="json")
        warm = resolved.warm_start
        if warm is None or warm.values is None:
            raise SystemExit(f"{template_name}: the pool stack takes a start of given values")
        config["start_values"] = dict(warm.values)
        setup = run_setup(config)
        stages = [s.model_dump() for s in resolved.stages or []]
        t0 = time.monotonic()
        rows: list[tuple[int, int, dict[str, Any], float]] = []
        previous: dict[str, float] | None = None
        for stage in setup.stages:
            opt = Optimization.create(
                stage.config,
                stage.settings,
                start=carry_over(stage.space, setup.start_values, previous),
                space=stage.space,
            )
            while opt.stop_reason is None:
                opt.step(self.evaluator)
                record = opt.history[-1]
                rows.append(
                    (
                        len(rows),
                        stage.index,
                        record.get("best_metrics") or {},
                        time.monotonic() - t0,
                    )
                )
                if stage_stop(stage, record) is not None:
                    break
            print(
                f"  seed {seed}: {stage.name} done ({plural(opt.generation, 'generation')}, best "
                f"{opt.best_cost:.2f}, {time.monotonic() - t0:.0f} s)",
                flush=True,
            )
            previous = opt.best_values
        last = setup.stage(setup.last_stage)
        return Outcome(
            seed=seed,
            state="COMPLETED",
            generations=len(rows),
            total_s=time.monotonic() - t0,
            first_walk=first_walk(rows, stages, bool(config["planar"])),
            values=dict(previous or {}),
            config=last.config,
            stages=[s.name for s in setup.stages],
        )


# ---------------------------------------------------------------------- the report
def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min ({seconds:.0f} s)"


def report(outcome: Outcome, scale: float) -> bool:
    """Print one seed's figures; True if its run found a 20 s walk."""
    from bench.gaits import human_checks_of, walk_checks
    from worker.sim import simulate

    where = f"run {outcome.run_id}, " if outcome.run_id is not None else ""
    print(
        f"seed {outcome.seed}: {where}{outcome.state}, {outcome.generations} generations over "
        f"{len(outcome.stages)} stages, total wall time {minutes(outcome.total_s)}"
    )
    if outcome.first_walk is None:
        budget = f" at budget scale {scale:g}" if scale != 1.0 else ""
        print(f"  no 20 s walk: no generation's best passed the 20 s check{budget}")
    else:
        generation, stage, wall = outcome.first_walk
        print(
            f"  first 20 s walk passing the 20 s check: generation {generation} "
            f"({outcome.stages[stage]}), after {minutes(wall)}"
        )
    if not outcome.values:
        print("  no best to judge (no generation told)")
        return False
    duration = max(CHECK_S, float(outcome.config.duration))
    config = outcome.config.replace(duration=duration, record=True)
    result = simulate(dict(outcome.values), config)
    checks, _ = walk_checks(result, config, duration)
    human, human_checks, _ = human_checks_of(result, outcome.values, config)
    walks = all(passed for _, passed in checks)
    print(f"  final best over {duration:g} s: 20 s check {'PASS' if walks else 'FAIL'}")
    for text, passed in checks:
        print(f"    [{'PASS' if passed else 'FAIL'}] {text}")
    human_ok = all(passed for _, passed in human_checks)
    score = human.get("score")
    print(
        f"  human-likeness score {'–' if score is None else f'{score:.0f}/100'}, model revision "
        f"{config.model}; human-like criteria: {'PASS' if human_ok else 'FAIL'}"
    )
    for text, passed in human_checks:
        print(f"    [{'PASS' if passed else 'FAIL'}] {text}")
    return outcome.first_walk is not None


def seeds_of(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seeds separated by commas, got {text!r}"
        ) from None
    if not seeds:
        raise argparse.ArgumentTypeError("name at least one seed")
    return seeds


def positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    from catalogue import TEMPLATES

    # the API's test client (in this process) warns of its HTTP library, not of the service
    warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient`")

    p = argparse.ArgumentParser(prog="python -m bench.discovery", description=__doc__)
    p.add_argument("--seeds", type=seeds_of, default=[1, 2, 3], help="e.g. 1,2,3 (one run each)")
    p.add_argument("--stack", choices=["embedded", "pool"], default="embedded")
    p.add_argument(
        "--budget-scale",
        type=positive,
        default=1.0,
        help="multiply every stage's generations (e.g. 0.05 for a short try)",
    )
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--template", choices=list(TEMPLATES), default="discover-walk")
    args = p.parse_args(argv)
    template = TEMPLATES[args.template]
    stages = scaled_stages(template, args.budget_scale)
    print(
        f"{args.template}: {template.source}, {len(stages)} stages of "
        f"{', '.join(str(s['generations']) for s in stages)} generations"
        + (f" (budget scale {args.budget_scale:g})" if args.budget_scale != 1.0 else "")
        + f"; {args.stack} stack, {args.workers} worker processes, seeds "
        + ", ".join(map(str, args.seeds)),
        flush=True,
    )
    stack: Embedded | Pool = (
        Embedded(args.workers) if args.stack == "embedded" else Pool(args.workers)
    )
    found: list[Outcome] = []
    try:
        for seed in args.seeds:
            outcome = stack.discover(args.template, seed, args.budget_scale)
            if report(outcome, args.budget_scale):
                found.append(outcome)
    finally:
        stack.close()
    times = [o.first_walk[2] for o in found if o.first_walk is not None]
    summary = f"{len(found)}/{len(args.seeds)} seeds found a 20 s walk"
    if times:
        summary += f"; median wall time to it {minutes(statistics.median(times))}"
    print(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
