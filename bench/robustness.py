"""How the gait library survives the world: survival rates under perturbations, no re-optimizing.

    nice -n 5 python -m bench.robustness [--markdown] [--workers 2] [--duration 20] [--model N]
                                         [NAME ...]

Every shipped controller (data/controllers/*.json, each on the model revision its metadata
names, or on revision N with --model) is replayed for 20 s under each perturbation alone (docs/model.md, "Perturbations"):

- torso pushes of 50 N and 100 N for 0.1 s, sideways (to the left; 3D models only), forward
  and backward (heading frame), each starting at six phases of the gait: 6.0, 6.18, …, 6.9 s;
- a ground slope of −5° and +5° that starts 3 m ahead, after level ground (the walker walks
  onto it; tilted gravity that follows the ground under the centre of mass, `slope_start_m`);
- body mass −10 % and +10 % (`SimConfig.mass`: the whole body is scaled by de Leva's tables and
  the muscles' forces with mass^(2/3), as for any body mass);
- a time step of 0.5 ms instead of 1 ms.

A rollout survives when the model does not fall (COM above 0.7 m) within the duration. A push
row is the share of its six phases survived; the others are "ok" or the fall's time. The
unperturbed rollout is checked too (it should walk on). Rollouts run in a process pool.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from worker.optimize.library import controller_path, list_controllers, load_controller
from worker.sim import MODELS

PUSH_TIMES = tuple(float(t) for t in np.round(np.linspace(6.0, 6.9, 6), 3))
PUSH_DURATION = 0.1  # s
PUSH_FORCES = (50.0, 100.0)  # N
#: the slopes start this far ahead [m]: level ground first, as a walker meets a hill
SLOPE_START_M = 3.0
DIRECTIONS = {  # unit force in the heading frame (forward, left, up)
    "sideways": (0.0, 1.0, 0.0),
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
}
SINGLE = {  # label -> what it does to the controller's SimConfig
    "slope −5°": lambda c: {"slope_deg": -5.0, "slope_start_m": SLOPE_START_M},
    "slope +5°": lambda c: {"slope_deg": 5.0, "slope_start_m": SLOPE_START_M},
    "mass −10 %": lambda c: {"mass": round(c.mass * 0.9, 6)},
    "mass +10 %": lambda c: {"mass": round(c.mass * 1.1, 6)},
    "0.5 ms step": lambda c: {"timestep": 0.0005},
}


@dataclass(frozen=True)
class Task:
    controller: str  # path
    row: str  # the table's row label
    changes: dict


def _run(task: Task) -> tuple[Task, bool, float | None]:
    from worker.sim import simulate

    c = load_controller(task.controller)
    result = simulate(dict(c.values), c.config(duration=DURATION[0]).replace(**task.changes))
    return task, not result.metrics["fell"], result.metrics["fall_time"]


DURATION = [20.0]


def _init(duration: float) -> None:
    DURATION[0] = duration


def tasks_for(path: Path, duration: float, model: int | None = None) -> list[Task]:
    """The controller's rollouts, on its own model revision or on `model`."""
    config = load_controller(path).config(duration=duration)
    base: dict[str, Any] = {} if model is None else {"model": model}
    config = config.replace(**base)
    out = [Task(str(path), "unperturbed", dict(base))]
    for direction, unit in DIRECTIONS.items():
        if direction == "sideways" and config.planar:
            continue
        for force in PUSH_FORCES:
            for t in PUSH_TIMES:
                push = {
                    "time": t,
                    "duration": PUSH_DURATION,
                    "force": [force * u for u in unit],
                    "body": "torso",
                    "frame": "heading",
                }
                row = f"{direction} {force:g} N"
                out.append(Task(str(path), row, {**base, "pushes": [push]}))
    for label, change in SINGLE.items():
        out.append(Task(str(path), label, {**base, **change(config)}))
    return out


def rows() -> list[str]:
    return [
        "unperturbed",
        *(f"{d} {f:g} N" for d in DIRECTIONS for f in PUSH_FORCES),
        *SINGLE,
    ]


def table(results: dict[str, dict[str, list[tuple[bool, float | None]]]], markdown: bool) -> str:
    names = list(results)
    head = ["", *names]
    body = []
    for row in rows():
        cells = [row]
        for name in names:
            got = results[name].get(row)
            if not got:
                cells.append("–")
            elif len(got) == 1:
                ok, fall = got[0]
                cells.append("ok" if ok else f"falls ({fall:.1f} s)")
            else:
                cells.append(f"{100 * sum(ok for ok, _ in got) / len(got):.0f} %")
        body.append(cells)
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in body]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in [head, *body]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.robustness")
    parser.add_argument("controllers", nargs="*", help="names or files (default: the library)")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--markdown", action="store_true", help="print the table in Markdown")
    parser.add_argument(
        "--model",
        type=int,
        choices=MODELS,
        help="replay on this model revision instead of the one each controller was made on",
    )
    args = parser.parse_args(argv)
    paths = [controller_path(c) for c in args.controllers] or list_controllers()
    if not paths:
        print("no controllers in data/controllers/")
        return 1
    # the 3D controllers first, then the planar ones, in the library's order
    paths = sorted(paths, key=lambda p: (load_controller(p).config().planar, p.stem))
    tasks = [t for p in paths for t in tasks_for(p, args.duration, args.model)]
    results: dict[str, dict[str, list[tuple[bool, float | None]]]] = {
        load_controller(p).name: {} for p in paths
    }
    names = {str(p): load_controller(p).name for p in paths}
    start = time.monotonic()
    with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(args.duration,)) as pool:
        for task, ok, fall in pool.map(_run, tasks, chunksize=1):
            results[names[task.controller]].setdefault(task.row, []).append((ok, fall))
    print(
        f"{len(tasks)} rollouts of {args.duration:g} s in {time.monotonic() - start:.0f} s "
        f"({args.workers} workers"
        + (f", on model revision {args.model}" if args.model is not None else "")
        + f"); survival over push phases {', '.join(map(str, PUSH_TIMES))} s"
    )
    print(table(results, args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
