"""Staged optimization: how the gait library's controllers are made.

A curriculum is a list of stages, each an ``Optimization`` (worker.optimize.engine: CMA-ES over
the normalized free parameters, bounds respected) that starts at the previous stage's best:

    objective:duration:generations:sigma[,objective:duration:generations:sigma...]

e.g. ``bootstrap:3:60:0.6,bootstrap:5:100:0.4,paper:10:80:0.2,paper:20:40:0.12``. A stage may
end in a fifth field, ``ipopN`` or ``bipopN``: it then runs N restarts after its first run, all
from the same start, and hands on the best of them (``worker.optimize.restarts``; e.g.
``paper:10:60:0.2:ipop2`` runs 16, 32 and 64 candidates a generation). The
bootstrap objective (see ``worker.sim.config.OBJECTIVES``) takes a controller that falls to one
that walks on; the paper's objective then refines it over longer rollouts. Candidates are
evaluated by the shared evaluators (``ProcessPoolEvaluator`` with ``--workers`` processes, or
in this process with one), in a fixed order, so the same command gives the same controller;
a failed candidate gets the shared penalty cost (``worker.optimize.evaluate.penalty_cost``).
Each stage runs its generations unless a CMA-ES criterion (pycma's default tolerances) ends it
first; stage ``si`` is seeded with ``--seed + si``.

    python -m worker.optimize.curriculum --preset planar-walk-1.25 \\
        --stages bootstrap:3:60:0.6,bootstrap:5:100:0.4 --out data/controllers/x.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from catalogue.world import sim_fields
from worker.argtypes import positive_int
from worker.optimize import robust, whatif
from worker.optimize import world as worldflags
from worker.optimize.engine import Optimization
from worker.optimize.evaluate import Evaluation
from worker.optimize.evaluators import InProcessEvaluator, ProcessPoolEvaluator
from worker.optimize.restarts import Restarts, schedule
from worker.optimize.settings import OptimizerSettings
from worker.optimize.space import carry_over, restrict
from worker.sim import (
    EFFORTS,
    MODELS,
    OBJECTIVES,
    PRESETS,
    ConfigError,
    ParamError,
    load_params,
    param_space,
)

# pycma's own default tolerances: a stage runs its generations unless the search has collapsed
STAGE_TOLFUN = 1e-11
STAGE_TOLX = 1e-11


def stage_settings(generations: int, sigma: float, popsize: int, seed: int) -> OptimizerSettings:
    """A stage's optimizer settings: a fixed number of generations, no stagnation stop."""
    return OptimizerSettings(
        popsize=popsize,
        sigma0=sigma,
        seed=seed,
        max_generations=generations,
        tolfun=STAGE_TOLFUN,
        tolx=STAGE_TOLX,
        stagnation_generations=None,
        time_budget_s=None,
    )


def _start_metadata(path: Path | None) -> dict:
    """The metadata of the file a stage starts from ({} for a bare parameter file)."""
    if path is None:
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    meta = data.get("metadata") if isinstance(data, dict) else None
    return meta if isinstance(meta, dict) else {}


def parse_stages(text: str) -> list[tuple[str, float, int, float, Restarts | None]]:
    """``objective:duration:generations:sigma[:ipopN|bipopN]``, comma-separated."""
    stages = []
    for part in text.split(","):
        bits = part.split(":")
        if len(bits) not in (4, 5):
            raise ValueError(
                f"--stages: {part!r} is not objective:duration:generations:sigma[:ipopN|bipopN]"
            )
        obj, dur, gens, sig = bits[:4]
        if obj not in OBJECTIVES:
            raise ValueError(f"--stages: unknown objective {obj!r}")
        try:
            restarts = Restarts.parse(bits[4]) if len(bits) == 5 else None
        except ValueError as exc:
            raise ValueError(f"--stages: {part!r}: {exc}") from None
        stages.append((obj, float(dur), int(gens), float(sig), restarts))
    return stages


def _commit() -> str | None:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def held(space: Any, names: list[str]) -> Any:
    """``space`` with the parameters ``names`` held at their starting values (not free)."""
    unknown = [n for n in names if n not in space.free]
    if unknown:
        raise ValueError(f"--hold: {unknown[0]!r} is not a free parameter of this model")
    return restrict(space, [n for n in space.free if n not in set(names)]) if names else space


def _select(
    evaluator: Any,
    config: Any,
    settings: robust.RobustSettings,
    candidates: robust.Candidates,
    m: int,
    stage: int,
) -> tuple[dict[str, float], float, dict[str, Any] | None, dict[str, Any]]:
    """A robust stage's keep, chosen on M held-out worlds: its values, held-out cost and
    metrics, and the record of the choice for the controller's metadata."""
    # the RobustEvaluator's inner evaluator: the held-out worlds are given here
    choice = robust.choose(evaluator.inner, config, settings, candidates, m)
    first, *rest = choice.report()
    print(f"stage {stage}: {first}", *rest, sep="\n", flush=True)
    record = {"stage": stage, **choice.record()}
    return choice.values, choice.evaluation.cost, choice.evaluation.metrics, record


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m worker.optimize.curriculum")
    p.add_argument("--preset", default="planar-walk-1.25")
    p.add_argument("--stages", required=True)
    p.add_argument("--from", dest="start", type=Path, help="start from this parameter set")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change one starting value (repeatable)",
    )
    p.add_argument(
        "--hold",
        action="append",
        default=[],
        metavar="NAME",
        help="keep one parameter at its starting value through every stage (repeatable)",
    )
    p.add_argument("--popsize", type=positive_int, default=16)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--target-speed", type=float)
    p.add_argument("--effort", choices=EFFORTS, default="metabolic")
    p.add_argument("--w-effort", type=float, default=1.0, help="weight of the effort term")
    p.add_argument(
        "--model", type=int, choices=MODELS, default=1, help="model revision (docs/model.md)"
    )
    p.add_argument("--out", type=Path, required=True)
    whatif.add_arguments(p)
    worldflags.add_arguments(p)
    robust.add_arguments(p)
    robust.add_selection_arguments(p)
    a = p.parse_args(argv)
    try:
        robust_settings = robust.settings_from_args(a, a.seed)
        robust.check_selection(robust_settings, a.select_worlds, a.select_last)
        body = whatif.changes_from_args(a)
        preset = PRESETS[a.preset]
        stages = parse_stages(a.stages)
        world = worldflags.from_args(a, [duration for _, duration, *_ in stages])
        target = a.target_speed if a.target_speed is not None else preset.config.target_speed
        cfg = whatif.check(
            body,
            lambda **c: preset.config.replace(
                target_speed=target,
                effort=a.effort,
                w_effort=a.w_effort,
                model=a.model,
                **c,
                **sim_fields(world),
            ),
        )
        space = param_space(cfg)
        # a start made on the other model (a planar one for the 3D model) by name
        base = carry_over(space, load_params(a.start) if a.start else None)
        for item in a.set:
            name, _, value = item.partition("=")
            base[name] = float(value)
        base = space.validate(base)
        space = held(space, a.hold)
        runs = [
            schedule(restarts, a.popsize, sigma, gens, a.seed + si)
            for si, (_, _, gens, sigma, restarts) in enumerate(stages)
        ]
        settings = [  # every run's settings, checked before any stage runs
            [stage_settings(r.generations, r.sigma, r.popsize, r.seed) for r in stage_runs]
            for stage_runs in runs
        ]
        # read with the values: the start file may be rewritten while the stages run
        earlier = _start_metadata(a.start)
    except KeyError:
        sys.stderr.write(f"curriculum: --preset: unknown preset {a.preset!r}\n")
        return 2
    except (ValueError, ConfigError, ParamError, OSError) as e:
        sys.stderr.write(f"curriculum: {e}\n")
        return 2

    t0 = time.time()
    best_values: dict[str, float] = base
    best_cost: float | None = None
    best_metrics: dict[str, Any] | None = None
    generations = 0
    evaluator: Any = InProcessEvaluator() if a.workers == 1 else ProcessPoolEvaluator(a.workers)
    if robust_settings is not None:
        evaluator = robust.RobustEvaluator(evaluator, robust_settings)
    restart_log: list[dict[str, Any]] = []
    selections: list[dict[str, Any]] = []
    with evaluator:
        for si, (objective, duration, _, _, restarts) in enumerate(stages):
            stage_config = cfg.replace(duration=duration, objective=objective)
            if robust_settings is not None:  # each stage meets its own worlds, as its seed
                evaluator.settings = dataclasses.replace(robust_settings, seed=a.seed + si)
            stage_start = best_values
            stage_best: Optimization | None = None
            candidates = robust.Candidates(a.select_last) if a.select_worlds else None
            for run, run_settings in zip(runs[si], settings[si], strict=True):
                opt = Optimization.create(
                    stage_config, run_settings, start=stage_start, space=space
                )
                label = f"stage {si}" if restarts is None else f"stage {si} run {run.index}"

                def progress(
                    opt: Optimization,
                    _evaluations: list[Evaluation],
                    label: str = label,
                    objective: str = objective,
                    duration: float = duration,
                    candidates: robust.Candidates | None = candidates,
                    prefix: str = "" if restarts is None else f"run {run.index} ",
                ) -> None:
                    record = opt.history[-1]
                    m = record.get("best_metrics") or {}
                    if candidates is not None:
                        candidates.after_generation(opt, prefix)
                    print(
                        f"{label} ({objective}, {duration:g} s) gen {record['generation'] - 1}: "
                        f"best {record['best_cost']:.2f} median {record['median_cost']:.2f} "
                        f"speed {m.get('mean_speed') or 0:.2f} fell {m.get('fell')} "
                        f"sigma {record['sigma']:.3f} {time.time() - t0:.0f} s",
                        flush=True,
                    )

                opt.run(evaluator, on_generation=progress)
                generations += opt.generation
                if candidates is not None:
                    candidates.after_run(opt, "" if restarts is None else f"run {run.index} ")
                if restarts is not None:
                    restart_log.append(
                        {
                            "stage": si,
                            "run": run.index,
                            "regime": run.regime,
                            "popsize": run.popsize,
                            "sigma": run.sigma,
                            "generations": opt.generation,
                            "seed": run.seed,
                            "best_cost": opt.best_cost,
                        }
                    )
                    print(
                        f"{label}: best {opt.best_cost:.3f} ({run.regime}, "
                        f"{run.popsize} a generation, sigma {run.sigma:.3g})",
                        flush=True,
                    )
                # the first of equal costs wins: a restart must do better to replace a run
                if stage_best is None or opt.best_cost < stage_best.best_cost:
                    stage_best = opt
            assert stage_best is not None
            best_values = stage_best.best_values
            best_cost = stage_best.best_cost
            best_metrics = (stage_best.best_evaluation or {}).get("metrics")
            if candidates is not None and robust_settings is not None:
                best_values, best_cost, best_metrics, record = _select(
                    evaluator, stage_config, robust_settings, candidates, a.select_worlds, si
                )
                selections.append(record)
    own_command = "python -m worker.optimize.curriculum " + shlex.join(argv or sys.argv[1:])
    own_wall = round(time.time() - t0, 1)
    chain, wall = [own_command], own_wall
    if earlier.get("command"):
        # the start's own chain comes first: the file then says everything that made it
        chain = list(earlier.get("chain") or [earlier["command"]]) + chain
        wall += float(earlier.get("total_wall_time_s", earlier.get("wall_time_s")) or 0.0)
        generations += int(earlier.get("generations") or 0)
    meta = {
        "preset": a.preset,
        "target_speed": target,
        "duration": stages[-1][1],
        "effort": a.effort,
        "w_effort": a.w_effort,
        "planar": cfg.planar,
        "gait": cfg.gait,
        "model": a.model,
        "objective": stages[-1][0],
        "seed": a.seed,
        "generations": generations,
        "popsize": a.popsize,
        "stages": a.stages,
        "held": a.hold or None,  # the parameters kept at their starting values
        "wall_time_s": own_wall,  # this command's, as `gaitlab optimize` writes it
        "total_wall_time_s": round(wall, 1),  # the whole chain's
        "command": " && ".join(chain),
        "chain": chain,
        "commit": _commit(),
        "cost": best_cost,
        "metrics": best_metrics,
        "robust": None if robust_settings is None else robust_settings.to_dict(),
        "restarts": restart_log or None,
        # each robust stage's choice on its held-out worlds (--select-worlds)
        "selection": selections or None,  # each run of the stages that restart, and its best
        "world": world or None,  # the world every rollout met, as a run's `world` gives it
        **body,  # a what-if body's changes, read back by the controller's config
        **sim_fields(world),  # and the world's, replayed with it
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(
        json.dumps({"name": a.out.stem, "values": best_values, "metadata": meta}, indent=1) + "\n"
    )
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
