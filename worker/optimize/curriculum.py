"""Staged optimization: how the gait library's controllers are made.

A curriculum is a list of stages, each a CMA-ES run (the `cma` package's ask/tell, over the
normalized free parameters, bounds respected) that starts at the previous stage's best:

    objective:duration:generations:sigma[,objective:duration:generations:sigma...]

e.g. ``bootstrap:3:60:0.6,bootstrap:5:100:0.4,paper:10:80:0.2,paper:20:40:0.12``. The
bootstrap objective (see ``worker.sim.config.OBJECTIVES``) takes a controller that falls to one
that walks on; the paper's objective then refines it over longer rollouts. Candidates are
evaluated by a local process pool (``--workers``), in a fixed order, so the same command gives
the same controller.

    python -m worker.optimize.curriculum --preset planar-walk-1.25 \\
        --stages bootstrap:3:60:0.6,bootstrap:5:100:0.4 --out data/controllers/x.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import shlex
import subprocess
import sys
import time
from pathlib import Path

import cma
import numpy as np

from worker.argtypes import positive_int
from worker.sim import (
    EFFORTS,
    MODELS,
    OBJECTIVES,
    PRESETS,
    ConfigError,
    ParamError,
    SimConfig,
    load_params,
    param_space,
    simulate,
)

_SPACE = None
_PLANAR = False
_TARGET = 1.25
_GAIT = "walk"
_EFFORT = "metabolic"
_W_EFFORT = 1.0
_MODEL = 1


def _init(
    planar: bool, gait: str, target: float, effort: str, w_effort: float, model: int = 1
) -> None:
    global _SPACE, _PLANAR, _TARGET, _GAIT, _EFFORT, _W_EFFORT, _MODEL
    _PLANAR, _TARGET, _GAIT, _EFFORT, _W_EFFORT = planar, target, gait, effort, w_effort
    _MODEL = model
    _SPACE = param_space(SimConfig(gait=gait, planar=planar))


def _evaluate(args):
    z, duration, objective = args
    cfg = SimConfig(
        gait=_GAIT,
        duration=duration,
        planar=_PLANAR,
        target_speed=_TARGET,
        effort=_EFFORT,
        objective=objective,
        w_effort=_W_EFFORT,
        model=_MODEL,
    )
    try:
        r = simulate(_SPACE.from_normalized(z), cfg)
        return r.cost, r.metrics
    except Exception as e:  # a failed candidate gets a finite penalty, the stage goes on
        return 1e6, {"error": f"{type(e).__name__}: {e}"}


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


def parse_stages(text: str) -> list[tuple[str, float, int, float]]:
    stages = []
    for part in text.split(","):
        bits = part.split(":")
        if len(bits) != 4:
            raise ValueError(f"--stages: {part!r} is not objective:duration:generations:sigma")
        obj, dur, gens, sig = bits
        if obj not in OBJECTIVES:
            raise ValueError(f"--stages: unknown objective {obj!r}")
        stages.append((obj, float(dur), int(gens), float(sig)))
    return stages


def _commit() -> str | None:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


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
    a = p.parse_args(argv)
    try:
        preset = PRESETS[a.preset]
        stages = parse_stages(a.stages)
        target = a.target_speed if a.target_speed is not None else preset.config.target_speed
        cfg = preset.config.replace(target_speed=target, effort=a.effort)
        space = param_space(cfg)
        base = dict(space.initial)
        if a.start:
            base.update({k: v for k, v in load_params(a.start).items() if k in space.names})
        for item in a.set:
            name, _, value = item.partition("=")
            base[name] = float(value)
        base = space.validate(base)
        # read with the values: the start file may be rewritten while the stages run
        earlier = _start_metadata(a.start)
    except KeyError:
        sys.stderr.write(f"curriculum: --preset: unknown preset {a.preset!r}\n")
        return 2
    except (ValueError, ConfigError, ParamError, OSError) as e:
        sys.stderr.write(f"curriculum: {e}\n")
        return 2

    z0 = space.to_normalized(base)
    lo, hi = space.normalized_bounds()
    t0 = time.time()
    history = []
    best_values, best_cost, best_metrics = base, None, None
    ctx = mp.get_context("forkserver")
    with ctx.Pool(
        a.workers,
        initializer=_init,
        initargs=(cfg.planar, cfg.gait, target, a.effort, a.w_effort, a.model),
    ) as pool:
        for si, (objective, duration, gens, sigma) in enumerate(stages):
            es = cma.CMAEvolutionStrategy(
                z0,
                sigma,
                {
                    "popsize": a.popsize,
                    "bounds": [list(lo), list(hi)],
                    "seed": a.seed + si,
                    "verbose": -9,
                },
            )
            stage_best = (np.inf, z0, None)
            for g in range(gens):
                X = es.ask()
                res = pool.map(_evaluate, [(x, duration, objective) for x in X])
                costs = [c for c, _ in res]
                es.tell(X, costs)
                i = int(np.argmin(costs))
                if costs[i] < stage_best[0]:
                    stage_best = (costs[i], X[i], res[i][1])
                m = res[i][1]
                history.append(
                    {
                        "stage": si,
                        "generation": g,
                        "best": costs[i],
                        "median": float(np.median(costs)),
                        "sigma": es.sigma,
                    }
                )
                print(
                    f"stage {si} ({objective}, {duration:g} s) gen {g}: best {costs[i]:.2f} "
                    f"median {np.median(costs):.2f} speed {m.get('mean_speed', 0):.2f} "
                    f"fell {m.get('fell')} sigma {es.sigma:.3f} {time.time() - t0:.0f} s",
                    flush=True,
                )
            z0 = stage_best[1]
            best_cost, best_metrics = stage_best[0], stage_best[2]
            best_values = space.from_normalized(z0)
    own_command = "python -m worker.optimize.curriculum " + shlex.join(argv or sys.argv[1:])
    own_wall = round(time.time() - t0, 1)
    chain, wall, generations = [own_command], own_wall, sum(s[2] for s in stages)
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
        "wall_time_s": own_wall,  # this command's, as `gaitlab optimize` writes it
        "total_wall_time_s": round(wall, 1),  # the whole chain's
        "command": " && ".join(chain),
        "chain": chain,
        "commit": _commit(),
        "cost": best_cost,
        "metrics": best_metrics,
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(
        json.dumps({"name": a.out.stem, "values": best_values, "metadata": meta}, indent=1) + "\n"
    )
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
