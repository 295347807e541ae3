"""``gaitlab optimize``: run CMA-ES on a preset from the command line.

    gaitlab optimize --preset walk-1.25 --generations N --popsize L --workers W --out DIR
                     [--resume DIR] [--from PARAMS] [--sigma S] [--seed K] [--duration T]
                     [--target-speed V] [--effort metabolic|activation|torque] [--planar]
                     [--objective paper|bootstrap|paced] [--time-budget S] [--quiet]

After every generation DIR holds ``checkpoint.bin`` (resume with ``--resume DIR``),
``history.json`` (one record per generation) and ``best.json`` (the best parameter set as a
controller file: see ``worker.optimize.library``), each written atomically. Bad input prints
one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import math
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from catalogue.bodies import MODELS
from catalogue.choices import EFFORTS, OBJECTIVES
from catalogue.controllers import model_of
from catalogue.world import sim_fields
from worker.argtypes import nonnegative_int, positive_float, positive_int
from worker.optimize import robust, whatif
from worker.optimize import world as worldflags
from worker.optimize.engine import CheckpointError, Optimization
from worker.optimize.evaluate import Evaluation
from worker.optimize.evaluators import InProcessEvaluator, ProcessPoolEvaluator
from worker.optimize.library import REPO_ROOT, write_bytes_atomic, write_json_atomic
from worker.optimize.settings import OptimizerSettings, SettingsError
from worker.optimize.simconfig import config_to_dict, replace_config
from worker.optimize.warmstart import WarmStartError, adapt_values, load_parameter_set

CHECKPOINT_FILE = "checkpoint.bin"
HISTORY_FILE = "history.json"
BEST_FILE = "best.json"
#: the last generations' bests a held-out selection judges (--select-worlds), kept for --resume
CANDIDATES_FILE = "candidates.json"
#: options that define a run; a resumed run keeps its own
DEFINING = (
    "preset",
    "from_",
    "popsize",
    "sigma",
    "seed",
    "duration",
    "target_speed",
    "effort",
    "objective",
    "model",
)


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    defaults = OptimizerSettings()
    parser = _Parser(
        prog="gaitlab optimize",
        description="Optimize a reflex gait controller with CMA-ES.",
    )
    parser.add_argument("--preset", help="a worker.sim preset, e.g. walk-1.25 (default)")
    parser.add_argument(
        "--generations",
        type=positive_int,
        help=f"stop after this many generations in all (default {defaults.max_generations})",
    )
    parser.add_argument(
        "--popsize", type=positive_int, help=f"population size (default {defaults.popsize})"
    )
    parser.add_argument(
        "--workers", type=positive_int, help="rollout processes (default: all cores)"
    )
    parser.add_argument("--out", type=Path, help="run directory (default: the --resume one)")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR")
    parser.add_argument(
        "--from",
        dest="from_",
        metavar="PARAMS",
        help="start from a parameter set: a preset, a JSON file or a run directory",
    )
    parser.add_argument(
        "--sigma", type=positive_float, help=f"initial step size (default {defaults.sigma0})"
    )
    parser.add_argument(
        "--seed", type=nonnegative_int, help=f"random seed (default {defaults.seed})"
    )
    parser.add_argument("--duration", type=positive_float, help="simulated seconds a rollout")
    parser.add_argument("--target-speed", type=positive_float, help="target speed in m/s")
    parser.add_argument("--effort", choices=EFFORTS, help="effort model of the cost")
    parser.add_argument(
        "--objective",
        choices=OBJECTIVES,
        help="the paper's cost (default), the shaped bootstrap cost that seeds it, "
        "or the paper's cost holding the target speed (paced)",
    )
    parser.add_argument("--planar", action="store_true", help="the planar (sagittal) model")
    parser.add_argument(
        "--model",
        type=int,
        choices=MODELS,
        help="model revision (docs/model.md); default: the --from controller's, else the preset's",
    )
    parser.add_argument(
        "--time-budget", type=positive_float, metavar="S", help="stop after S s of generations"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    whatif.add_arguments(parser)
    worldflags.add_arguments(parser)
    robust.add_arguments(parser)
    robust.add_selection_arguments(parser)
    return parser


def code_commit() -> str:
    """The git commit of this code, with ``-dirty`` if the tree has changes; else 'unknown'."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}-dirty" if status else commit


def _presets() -> Any:
    from worker.sim import PRESETS

    return PRESETS


def reproduce_command(opt: Optimization) -> str:
    """The command line that reproduces this run's result from scratch.

    Rollout workers do not change results, so they are left out; the generation count is the
    one the run reached (stagnation and time-budget stops included).
    """
    meta, cfg, s = opt.metadata, opt.config, opt.settings
    parts = ["gaitlab", "optimize", "--preset", str(meta.get("preset"))]
    parts += ["--generations", str(opt.generation), "--popsize", str(s.popsize)]
    parts += ["--sigma", repr(s.sigma0), "--seed", str(s.seed)]
    for flag, key in (("--duration", "duration"), ("--target-speed", "target_speed")):
        if cfg.get(key) is not None:
            parts += [flag, repr(float(cfg[key]))]
    if cfg.get("effort") is not None:
        parts += ["--effort", str(cfg["effort"])]
    if cfg.get("objective") not in (None, "paper"):
        parts += ["--objective", str(cfg["objective"])]
    if cfg.get("planar") and not meta.get("preset_planar"):
        parts.append("--planar")
    if cfg.get("model") is not None:
        parts += ["--model", str(cfg["model"])]
    if meta.get("preset") in _presets():
        parts += whatif.to_flags(cfg, config_to_dict(_presets()[meta["preset"]].config))
    parts += worldflags.to_flags(cfg)
    parts += robust.to_flags(meta.get("robust"))
    if meta.get("select"):
        parts += ["--select-worlds", str(meta["select"]["worlds"])]
        parts += ["--select-last", str(meta["select"]["last"])]
    if meta.get("from"):
        parts += ["--from", str(meta["from"])]
    if meta.get("out"):
        parts += ["--out", str(meta["out"])]
    return shlex.join(parts)


def controller_name(opt: Optimization) -> str:
    meta, cfg = opt.metadata, opt.config
    name = str(meta.get("preset"))
    if cfg.get("planar") and not name.startswith("planar"):
        name = f"planar-{name}"
    if meta.get("preset_effort") and cfg.get("effort") != meta.get("preset_effort"):
        name = f"{name}-{cfg.get('effort')}"
    return name


def best_document(opt: Optimization) -> dict[str, Any]:
    """best.json: the best parameter set with what it takes to trust and reproduce it."""
    cfg = opt.config
    best = opt.best_evaluation or {}
    metadata = {
        "preset": opt.metadata.get("preset"),
        "gait": cfg.get("gait"),
        "target_speed": cfg.get("target_speed"),
        "duration": cfg.get("duration"),
        "effort": cfg.get("effort"),
        "objective": cfg.get("objective", "paper"),
        "planar": bool(cfg.get("planar", False)),
        "seed": opt.settings.seed,
        "generations": opt.generation,
        "popsize": opt.settings.popsize,
        "sigma0": opt.settings.sigma0,
        "wall_time_s": round(opt.elapsed_s, 3),
        "total_wall_time_s": round(opt.elapsed_s + (opt.metadata.get("from_wall_time_s") or 0), 3),
        "from_command": opt.metadata.get("from_command"),
        "command": reproduce_command(opt),
        "commit": opt.metadata.get("commit", "unknown"),
        "resumed_with_commits": opt.metadata.get("resumed_with_commits", []),
        "from": opt.metadata.get("from"),
        "cost": None if not math.isfinite(opt.best_cost) else opt.best_cost,
        "best_generation": opt.best_generation,
        "breakdown": best.get("breakdown"),
        "metrics": best.get("metrics"),
        "stop_reason": opt.stop_reason,
        "robust": opt.metadata.get("robust"),
        "written": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "config": cfg,
    }
    values = opt.best_values
    chosen = opt.metadata.get("selection")
    if chosen:  # the candidate kept on held-out worlds, with its cost and metrics there
        values = dict(chosen["values"])
        metadata.update(
            cost=chosen["cost"], breakdown=chosen["breakdown"], metrics=chosen["metrics"]
        )
        metadata["selection"] = {k: v for k, v in chosen.items() if k != "values"}
    return {"name": controller_name(opt), "values": values, "metadata": metadata}


def save_run(opt: Optimization, out: Path) -> None:
    """checkpoint.bin, history.json and best.json, each replaced atomically."""
    write_bytes_atomic(out / CHECKPOINT_FILE, opt.checkpoint())
    write_json_atomic(out / HISTORY_FILE, opt.history)
    write_json_atomic(out / BEST_FILE, best_document(opt))


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        return f"{value:.{digits}g}" if abs(value) >= 1e4 else f"{value:.{digits}f}"
    return str(value)


def headline(opt: Optimization) -> str:
    """Best and median cost, the best's speed and the step size, for the progress line."""
    last = opt.history[-1] if opt.history else {}
    speed = ((opt.best_evaluation or {}).get("metrics") or {}).get("mean_speed")
    return (
        f"best {_fmt(opt.best_cost, 2)}  median {_fmt(last.get('median_cost'), 2)}  "
        f"v {_fmt(speed, 2)} m/s  sigma {_fmt(last.get('sigma'), 3)}"
    )


def breakdown_line(opt: Optimization) -> str:
    """The best candidate's cost terms."""
    breakdown = (opt.best_evaluation or {}).get("breakdown") or {}
    terms = "  ".join(f"{k} {_fmt(v, 2)}" for k, v in breakdown.items())
    return f"best's cost terms: {terms or '-'}"


def status_line(opt: Optimization) -> str:
    return f"{headline(opt)}  [{breakdown_line(opt)}]"


def _read_history(run_dir: Path) -> list[dict[str, Any]] | None:
    """The history.json of a run directory (the checkpoint does not hold the history)."""
    try:
        history = json.loads((run_dir / HISTORY_FILE).read_text())
    except (OSError, ValueError):
        return None
    return history if isinstance(history, list) else None


def _prepare(args: argparse.Namespace) -> tuple[Optimization, Path]:
    """The optimization to run and its directory, from the parsed arguments."""
    if args.resume is not None:
        given = [name for name in DEFINING if getattr(args, name) is not None]
        given += [
            flag[2:]
            for flag, attr in (
                *whatif.FLAGS,
                *worldflags.FLAGS,
                *robust.FLAGS,
                *robust.SELECT_FLAGS,
            )
            if getattr(args, attr) is not None
        ]
        if args.planar:
            given.append("planar")
        if given:
            flag = "--" + given[0].rstrip("_").replace("_", "-")
            raise UsageError(f"{flag} cannot change a resumed run (it keeps its own)")
        path = args.resume / CHECKPOINT_FILE
        if not path.is_file():
            raise UsageError(f"--resume: no {CHECKPOINT_FILE} in {args.resume}")
        try:
            opt = Optimization.restore(path.read_bytes(), history=_read_history(args.resume))
        except CheckpointError as exc:
            raise UsageError(f"--resume: {exc}") from exc
        # a run stopped between writing its checkpoint and its history: keep what matches
        opt.history = [h for h in opt.history if int(h.get("generation", 0)) <= opt.generation]
        opt.extend(max_generations=args.generations, time_budget_s=args.time_budget)
        commit = code_commit()
        if commit != opt.metadata.get("commit"):
            resumed = opt.metadata.setdefault("resumed_with_commits", [])
            if commit not in resumed:
                resumed.append(commit)
        return opt, args.out or args.resume

    from worker.sim import PRESETS, param_space

    preset_name = args.preset or "walk-1.25"
    if preset_name not in PRESETS:
        raise UsageError(f"--preset: unknown preset {preset_name!r} (try {', '.join(PRESETS)})")
    if args.out is None:
        raise UsageError("--out DIR is required (or --resume DIR)")
    if (args.out / CHECKPOINT_FILE).exists():
        raise UsageError(f"--out: {args.out} already holds a run; continue it with --resume")
    preset_config = PRESETS[preset_name].config
    preset_dict = config_to_dict(preset_config)
    try:
        body = whatif.changes_from_args(args)
        whatif.check(body, lambda **c: replace_config(preset_config, **c))
        duration = args.duration if args.duration is not None else preset_config.duration
        body.update(sim_fields(worldflags.from_args(args, [duration])))
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    source = None
    if args.from_ is not None:
        try:
            source = load_parameter_set(args.from_)
        except WarmStartError as exc:
            raise UsageError(f"--from: {exc}") from exc
    model = args.model
    if model is None and source is not None:
        # a controller re-tuned goes on on the revision that made it, as `gaitlab simulate`
        # replays it there (a set that cannot say takes the preset's)
        model = model_of(source.metadata)
    try:
        config = replace_config(
            preset_config,
            model=model,
            duration=args.duration,
            target_speed=args.target_speed,
            effort=args.effort,
            objective=args.objective,
            planar=True if args.planar else None,
            **body,
        )
    except (TypeError, ValueError) as exc:
        raise UsageError(f"configuration: {exc}") from exc
    defaults = OptimizerSettings()
    settings = OptimizerSettings(
        popsize=args.popsize or defaults.popsize,
        sigma0=args.sigma or defaults.sigma0,
        seed=defaults.seed if args.seed is None else args.seed,
        max_generations=args.generations or defaults.max_generations,
        tolfun=defaults.tolfun,
        tolx=defaults.tolx,
        stagnation_generations=defaults.stagnation_generations,
        time_budget_s=args.time_budget,
    )
    try:
        robust_settings = robust.settings_from_args(args, settings.seed)
        robust.check_selection(robust_settings, args.select_worlds, args.select_last)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    start = None
    lineage: dict[str, Any] = {}
    if source is not None:
        try:
            warm = adapt_values(source.values, param_space(config))
        except WarmStartError as exc:
            raise UsageError(f"--from: {exc}") from exc
        start = warm.values
        previous = source.metadata
        earlier = previous.get("total_wall_time_s", previous.get("wall_time_s"))
        lineage = {
            "from_command": previous.get("command"),
            "from_wall_time_s": float(earlier) if isinstance(earlier, int | float) else None,
        }
    metadata = {
        **lineage,
        "preset": preset_name,
        "preset_planar": bool(preset_dict.get("planar", False)),
        "preset_effort": preset_dict.get("effort"),
        "from": args.from_,
        "out": str(args.out),
        "commit": code_commit(),
    }
    if robust_settings is not None:
        metadata["robust"] = robust_settings.to_dict()
    if args.select_worlds is not None:
        last = robust.Candidates(args.select_last).last
        metadata["select"] = {"worlds": args.select_worlds, "last": last}
    opt = Optimization.create(config, settings, start=start, metadata=metadata)
    return opt, args.out


def _summary(opt: Optimization, out: Path) -> Any:
    from rich.table import Table
    from rich.text import Text

    best = opt.best_evaluation or {}
    metrics = best.get("metrics") or {}
    table = Table(title=f"gaitlab optimize: {controller_name(opt)}", show_header=False)
    table.add_column("quantity", style="bold")
    table.add_column("value")
    rows: list[tuple[str, Any]] = [
        ("generations", opt.generation),
        ("stopped because", opt.stop_reason or "interrupted"),
        ("evaluations", sum(h["evaluations"] for h in opt.history)),
        ("best cost", opt.best_cost),
        ("found in generation", opt.best_generation),
    ]
    rows += [(f"  {k}", v) for k, v in (best.get("breakdown") or {}).items()]
    for key, label in (
        ("mean_speed", "mean speed [m/s]"),
        ("distance_m", "distance [m]"),
        ("fall_time", "fall time [s]"),
        ("stride_length_m", "stride length [m]"),
        ("stride_frequency_hz", "stride frequency [Hz]"),
        ("cost_of_transport", "cost of transport [J/(kg m)]"),
    ):
        if key in metrics:
            rows.append((label, metrics[key]))
    chosen = opt.metadata.get("selection")
    if chosen:
        rows += [
            (f"kept on {chosen['worlds']} held-out worlds", chosen["chosen"]),
            ("  its held-out cost", chosen["cost"]),
        ]
    rows += [("wall time [s]", opt.elapsed_s), ("run directory", str(out))]
    for label, value in rows:
        table.add_row(Text(label), Text(_fmt(value)))
    return table


def _run(opt: Optimization, out: Path, workers: int | None, quiet: bool) -> int:
    from rich.console import Console, Group
    from rich.live import Live
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    err = Console(stderr=True)
    out_console = Console()
    save_run(opt, out)
    select = opt.metadata.get("select") or {}
    candidates = robust.Candidates(int(select["last"])) if select else None
    if candidates is not None:
        candidates.restore_tail(_read_json(out / CANDIDATES_FILE), opt.generation)
    if opt.stop_reason is not None and (candidates is None or "selection" in opt.metadata):
        out_console.print(_summary(opt, out))
        return 0
    inner: Any = InProcessEvaluator() if workers == 1 else ProcessPoolEvaluator(workers)
    evaluator = inner
    if opt.metadata.get("robust"):
        evaluator = robust.RobustEvaluator(
            inner, robust.RobustSettings.from_dict(opt.metadata["robust"])
        )
    live = not quiet and err.is_terminal
    progress = Progress(
        TextColumn("generation"),
        MofNCompleteColumn(),
        BarColumn(bar_width=20),
        TextColumn("{task.fields[headline]}", markup=False),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err,
    )
    terms = Text(breakdown_line(opt), style="dim")
    task = progress.add_task(
        "optimize",
        total=opt.settings.max_generations,
        completed=opt.generation,
        headline=headline(opt),
    )
    display = Live(Group(progress, terms), console=err, refresh_per_second=4) if live else None

    def on_generation(opt: Optimization, evaluations: list[Evaluation]) -> None:
        if candidates is not None:  # before the checkpoint: a resumed run tells it again
            candidates.after_generation(opt)
            write_json_atomic(out / CANDIDATES_FILE, candidates.tail_document())
        save_run(opt, out)
        progress.update(task, completed=opt.generation, headline=headline(opt))
        terms.plain = breakdown_line(opt)
        if not live and not quiet:
            err.print(
                f"generation {opt.generation}/{opt.settings.max_generations}  {status_line(opt)}",
                highlight=False,
                markup=False,
                soft_wrap=True,
            )

    try:
        with evaluator, display or contextlib.nullcontext():
            opt.run(evaluator, on_generation)
            if candidates is not None:  # on the same processes
                _select_held_out(opt, inner, candidates, int(select["worlds"]), err)
                save_run(opt, out)
    except KeyboardInterrupt:
        err.print(
            f"interrupted after generation {opt.generation}; continue with --resume {out}",
            markup=False,
        )
        out_console.print(_summary(opt, out))
        return 130
    out_console.print(_summary(opt, out))
    return 0


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _select_held_out(
    opt: Optimization, inner: Any, candidates: robust.Candidates, m: int, err: Any
) -> None:
    """The run's keep, chosen on M held-out worlds (``robust.choose``) among its last
    generations' bests, its kept best and its final mean; stored in ``metadata.selection``."""
    candidates.after_run(opt)
    settings = robust.RobustSettings.from_dict(opt.metadata["robust"])
    choice = robust.choose(inner, opt.config, settings, candidates, m)
    for line in choice.report():
        err.print(line, markup=False, highlight=False)
    e = choice.evaluation
    opt.metadata["selection"] = {
        **choice.record(),
        "values": choice.values,
        "cost": e.cost,
        "breakdown": e.breakdown,
        "metrics": e.metrics,
    }


def optimize_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gaitlab optimize``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        opt, out = _prepare(args)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (UsageError, SettingsError, WarmStartError) as exc:
        print(f"gaitlab optimize: error: {exc}", file=sys.stderr)
        return 2
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"gaitlab optimize: error: --out: {exc.strerror}: {out}", file=sys.stderr)
        return 2
    return _run(opt, out, args.workers, args.quiet)


def report_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gaitlab report`` (see worker.optimize.report)."""
    from worker.optimize.report import report_main as main

    return main(argv)


def export_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gaitlab export CONTROLLER.json``: the controller replayed (recording)
    and written as an OpenSim motion (.mot) or states (.sto) file (catalogue/opensim.py)."""
    from catalogue import opensim
    from worker.optimize.evaluate import json_safe
    from worker.optimize.library import ControllerError, load_controller, validate_controller
    from worker.sim import simulate

    parser = _Parser(
        prog="gaitlab export",
        description="Replay a controller file and write its gait as an OpenSim file.",
    )
    parser.add_argument("controller", help="a controller file (or a library name)")
    parser.add_argument("--format", choices=opensim.FORMATS, required=True)
    parser.add_argument("--out", type=Path, required=True, help="the file to write")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: its own)")
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise UsageError(f"--duration: expected a positive number, got {args.duration}")
        controller = load_controller(args.controller)
        validate_controller(controller)
        config = controller.config(duration=args.duration, record=True)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (UsageError, ControllerError) as exc:
        print(f"gaitlab export: error: {exc}", file=sys.stderr)
        return 2
    document = json_safe(simulate(controller.values, config).to_dict())
    try:
        text = opensim.export(document, args.format, controller.name)
        args.out.write_text(text)
    except (opensim.ExportError, OSError) as exc:
        print(f"gaitlab export: error: {exc}", file=sys.stderr)
        return 1
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(optimize_main())
