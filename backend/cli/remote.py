"""The remote client: `gaitlab submit`, `presets`, `templates`, `runs`, `compare`, `speeds`,
`watch`, `pause`, `resume`, `cancel`, `download`, `export`, and organising runs (`rename`, `tag`, `notes`,
`archive`, `delete`, `storage`), through the HTTP API (backend.client)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from backend.cli.common import (
    DEFAULT_URL,
    UsageError,
    add_format_options,
    clean,
    print_listing,
    say,
)
from catalogue import reference
from catalogue.runs import RUN_STATES
from catalogue.world import PUSH_SYNTAX, world_from_flags
from worker.argtypes import finite_float, nonnegative_int, positive_int

STATES = list(RUN_STATES)


def api_client(args: argparse.Namespace) -> Any:
    from backend.cli.serving import admin_token_file
    from backend.client import Client

    token = args.token or os.environ.get("GAITLAB_TOKEN")
    if not token:
        from backend.settings import get_settings

        path = admin_token_file(get_settings())
        token = path.read_text().strip() if path.exists() else None
    if not token:
        raise UsageError("no token: pass --token or set GAITLAB_TOKEN")
    return Client(args.url or os.environ.get("GAITLAB_URL") or DEFAULT_URL, token)


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


#: the run's world as flags (catalogue/world.py; the same as `gaitlab simulate`'s): flag, field
WORLD_FLAGS = (
    ("slope", "slope_deg"),
    ("slope_start", "slope_start_m"),
    ("sensor_noise", "sensor_noise"),
    ("motor_noise", "motor_noise"),
    ("noise_seed", "noise_seed"),
)


def _world_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The world the flags give (each replaces that field of a --file's or --set's world); the
    API checks the ranges and names the field it refuses."""
    try:
        return world_from_flags(
            args.push,
            {field: getattr(args, flag) for flag, field in WORLD_FLAGS},
            args.terrain_roughness,
            args.terrain_seed,
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def cmd_submit(args: argparse.Namespace) -> int:
    config: dict[str, Any] = {}
    if args.file:
        try:
            config = json.loads(Path(args.file).read_text())
        except (OSError, ValueError) as exc:
            raise UsageError(f"{args.file}: {exc}") from None
        if not isinstance(config, dict):
            raise UsageError(f"{args.file}: expected a JSON object")
    if args.preset:
        config["preset"] = args.preset
    if args.template:
        config["template"] = args.template
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE")
        config[key] = _value(value)
    world = _world_flags(args)
    if world:
        given = config.get("world")
        config["world"] = {**(given if isinstance(given, dict) else {}), **world}
    if "preset" not in config and "template" not in config:
        raise UsageError(
            "give a preset (--preset NAME) or a template (--template NAME); "
            "`gaitlab presets` and `gaitlab templates` list them"
        )
    with api_client(args) as api:
        run = api.submit(config)
        say(run["id"])
        if args.watch:
            return watch(api, run["id"])
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    from catalogue import PRESETS

    presets = list(PRESETS.values())
    print_listing(
        args.format,
        ["name", "gait", "target speed", "duration", "effort", "planar", "description"],
        [
            [p.name, p.gait, p.target_speed, p.duration, p.effort, p.planar, p.description]
            for p in presets
        ],
        [
            {
                "name": p.name,
                "gait": p.gait,
                "target_speed": p.target_speed,
                "duration": p.duration,
                "effort": p.effort,
                "planar": p.planar,
                "description": p.description,
            }
            for p in presets
        ],
    )
    return 0


def cmd_templates(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        items = api.templates()
    rows = [
        [
            t["name"],
            t["preset"],
            len(t["stages"]),
            sum(s["generations"] for s in t["stages"]),
            "; ".join(s["name"] for s in t["stages"]),
        ]
        for t in items
    ]
    print_listing(
        args.format, ["name", "preset", "stages", "generations", "stage names"], rows, items
    )
    return 0


def cmd_runs(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        page = api.runs(
            state=args.state,
            preset=args.preset,
            owner=args.owner,
            tag=args.tag,
            search=args.search,
            archived=args.archived,
            sort=args.sort,
            limit=args.limit,
        )
    rows = []
    for run in page["items"]:
        progress = run["progress"]
        rows.append(
            [
                run["id"],
                run["name"],
                run["state"],
                run["preset"],
                run["owner"]["name"],
                f"{progress['generation']}/{progress['max_generations']}",
                "" if run["best_cost"] is None else f"{run['best_cost']:.4g}",
                ", ".join(run["tags"]) + (" (archived)" if run["archived"] else ""),
                run["created_at"][:19].replace("T", " "),
            ]
        )
    columns = [
        "id",
        "name",
        "state",
        "preset",
        "owner",
        "generation",
        "best cost",
        "tags",
        "created",
    ]
    footer = f"{len(page['items'])} of {page['total']} runs"
    print_listing(args.format, columns, rows, page["items"], footer=footer)
    return 0


def _fixed(value: Any, digits: int = 2, unit: str = "") -> str:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return "-"
    return f"{value:.{digits}f}{' ' + unit if unit else ''}"


def _percent(value: Any) -> str:
    return "-" if not isinstance(value, int | float) else f"{100 * value:.0f} %"


def _summary_rows(compared: list[dict[str, Any]]) -> list[list[str]]:
    """One row per quantity, one column per run (the compare page's summary table)."""

    def row(label: str, cell: Callable[[dict[str, Any]], str]) -> list[str]:
        return [label, *(cell(c) for c in compared)]

    def human(key: str, digits: int = 1, unit: str = "") -> Callable[[dict[str, Any]], str]:
        return lambda c: _fixed((c["summary"]["human"] or {}).get(key), digits, unit)

    def band(c: dict[str, Any]) -> str:
        coverage = (c["summary"]["human"] or {}).get("band_coverage")
        if not coverage:
            return "-"
        return " / ".join(_percent(coverage.get(j)) for j in ("hip", "knee", "ankle"))

    def figures(c: dict[str, Any]) -> str:
        s = c["summary"]
        return "-" if s["generation"] is None else f"{s['source']} of generation {s['generation']}"

    return [
        row("state", lambda c: c["run"]["state"]),
        row("preset", lambda c: c["run"]["preset"]),
        row(
            "effort / objective",
            lambda c: f"{c['run']['sim']['effort']} / {c['run']['sim']['objective']}",
        ),
        row("target speed", lambda c: _fixed(c["run"]["sim"]["target_speed"], 2, "m/s")),
        row("best cost", lambda c: _cost(c["run"]["best_cost"])),
        row("figures from", figures),
        row("speed", lambda c: _fixed(c["summary"]["mean_speed"], 2, "m/s")),
        row("stride length", lambda c: _fixed(c["summary"]["stride_length_m"], 2, "m")),
        row("stride frequency", lambda c: _fixed(c["summary"]["stride_frequency_hz"], 2, "Hz")),
        row(
            "cost of transport", lambda c: _fixed(c["summary"]["cost_of_transport"], 2, "J/(kg·m)")
        ),
        row("peak vertical GRF", lambda c: _fixed(c["summary"]["peak_grf_bw"], 2, "BW")),
        row(
            "fall",
            lambda c: (
                "-"
                if c["summary"]["generation"] is None
                else "none"
                if c["summary"]["fall_time"] is None
                else _fixed(c["summary"]["fall_time"], 2, "s")
            ),
        ),
        row("human-likeness", human("score", 0)),
        row("hip / knee / ankle in band", band),
        row("cadence", human("cadence_steps_per_min", 0, "steps/min")),
        row("stance knee min", human("stance_knee_flexion_min_deg", 1, "°")),
        row("stance knee peak", human("stance_knee_flexion_peak_deg", 1, "°")),
        row("peak vertical GRF, 15 Hz", human("peak_grf_filtered_bw", 2, "BW")),
        row(
            "COM excursion",
            lambda c: (
                _fixed(100 * v, 1, "cm")
                if isinstance(
                    v := (c["summary"]["human"] or {}).get("com_vertical_excursion_m"), int | float
                )
                else "-"
            ),
        ),
        row("generations", lambda c: str(c["summary"]["generations"])),
        row("evaluations", lambda c: str(c["summary"]["evaluations"])),
        row("wall time", lambda c: _fixed(c["summary"]["wall_time_s"], 0, "s")),
    ]


def _shown(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    return json.dumps(value)


def cmd_compare(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        result = api.compare(args.runs)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    compared = result["runs"]
    columns = ["", *(f"#{c['run']['id']} {c['run']['name']}".strip() for c in compared)]
    print_listing("table", columns, _summary_rows(compared), [])
    differences = result["differences"]
    if not differences:
        say("no configuration field differs")
        return 0
    rows = [[d["field"], *(_shown(v) for v in d["values"])] for d in differences]
    print_listing(
        "table",
        ["differs", *(f"#{c['run']['id']}" for c in compared)],
        rows,
        [],
        footer=f"{len(differences)} configuration field{' differs' if len(differences) == 1 else 's differ'}",
    )
    return 0


def cmd_speeds(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        result = api.speeds(args.runs)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    columns = [
        "gait",
        "kind",
        "model",
        "speed [m/s]",
        "stride [m] (person)",
        "stride frequency [Hz] (person)",
        "cadence [steps/min]",
        "CoT [J/(kg·m)] (person)",
    ]
    rows = []
    for p in [*result["controllers"], *result["runs"]]:
        speed, gait = p["speed"], p["gait"]
        person = speed is not None and speed > 0
        cot = reference.COST_OF_TRANSPORT.get(gait, (None, None))
        rows.append(
            [
                p["name"] if p["kind"] == "controller" else f"#{p['run_id']} {p['name']}",
                f"{gait}, {'planar' if p['planar'] else '3D'}",
                f"rev {p['model']}",
                _fixed(speed),
                f"{_fixed(p['stride_length_m'])} "
                f"({_fixed(reference.stride_length_m(gait, speed)) if person else '-'})",
                f"{_fixed(p['stride_frequency_hz'])} "
                f"({_fixed(reference.stride_frequency_hz(gait, speed)) if person else '-'})",
                _fixed(p["cadence_steps_per_min"], 0),
                f"{_fixed(p['cost_of_transport'], 1)} ({cot[0]}–{cot[1]})",
            ]
        )
    print_listing(
        "table",
        columns,
        rows,
        [],
        footer="(person): a person's figure at that speed, catalogue/reference.py; speed is "
        "the rollout's mean",
    )
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        text = api.opensim(args.run, args.format, args.generation)
    if args.out == "-":
        sys.stdout.write(text)
        return 0
    path = Path(args.out or f"run-{args.run}.{args.format}")
    path.write_text(text)
    say(path)
    return 0


def watch(api: Any, run_id: int) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    run = api.run(run_id)
    total = run["progress"]["max_generations"]
    state = clean(run["state"])
    stages = run.get("stages") or []
    stage = (
        f", stage {run['stage'] + 1}: {clean(stages[run['stage']]['name'])}"
        if len(stages) > 1
        else ""
    )
    with Progress(
        TextColumn("run {task.fields[run]} {task.fields[state]}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best {task.fields[best]}", markup=False),
        TimeElapsedColumn(),
    ) as bar:
        task = bar.add_task(
            "run",
            total=total,
            completed=run["progress"]["generation"],
            run=run_id,
            state=state + stage,
            best=_cost(run["best_cost"]),
        )
        for event in api.events(run_id):
            if event.kind == "generation":
                bar.update(
                    task,
                    completed=event.data["progress"]["generation"],
                    best=_cost(event.data["best_cost"]),
                )
            elif event.kind == "state":
                state = clean(event.data["state"])
                bar.update(task, state=state + stage)
            elif event.kind == "stage":
                stage = f", stage {event.data['stage'] + 1}: {clean(event.data['name'])}"
                bar.update(task, state=state + stage)
    final = api.run(run_id)
    say(
        f"run {run_id} {final['state']}"
        + (f" ({final['stop_reason']})" if final["stop_reason"] else "")
        + (f": {final['error']}" if final["error"] else "")
        + f", best cost {_cost(final['best_cost'])}"
    )
    return 0 if final["state"] == "COMPLETED" else 1


def _cost(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def cmd_watch(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        return watch(api, args.run)


def _action(name: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        with api_client(args) as api:
            result = getattr(api, name)(args.run)
        say(f"run {result['id']} {result['state']}")
        return 0

    return run


def cmd_rename(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        run = api.update(args.run, name=args.name)
    say(f"run {run['id']} is named {run['name']!r}")
    return 0


def cmd_tag(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        run = api.run(args.run)
        if args.add or args.remove:
            # the API stores tags in lower case; so are they compared here
            removed = {t.strip().lower() for t in args.remove or []}
            tags = [t for t in run["tags"] if t not in removed]
            tags += [t for t in args.add or [] if t.strip().lower() not in tags]
            run = api.update(args.run, tags=tags)
    say(", ".join(run["tags"]) or "no tags")
    return 0


def cmd_notes(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        if args.file is None:
            sys.stdout.write(api.run(args.run)["notes"])
            return 0
        try:
            text = sys.stdin.read() if args.file == "-" else Path(args.file).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f"{args.file}: {exc}") from None
        run = api.update(args.run, notes=text)
    say(f"run {run['id']}: notes of {len(run['notes'])} characters stored")
    return 0


def cmd_archive(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        run = api.update(args.run, archived=not args.undo)
    say(f"run {run['id']} {'archived' if run['archived'] else 'no longer archived'}")
    return 0


def cmd_delete(args: argparse.Namespace) -> int:
    if not args.yes:
        if not sys.stdin.isatty():
            raise UsageError(f"deleting run {args.run} cannot be undone: pass --yes")
        answer = input(f"Delete run {args.run} and all its history? This cannot be undone [y/N] ")
        if answer.strip().lower() not in ("y", "yes"):
            say("not deleted")
            return 1
    with api_client(args) as api:
        api.delete(args.run)
    say(f"run {args.run} deleted")
    return 0


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return str(n)


def cmd_storage(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        storage = api.storage(args.run)
    kinds = ["generations", "candidates", "recordings", "checkpoints", "events"]
    print_listing(
        args.format,
        ["rows of", "rows", "bytes", "size"],
        [[k, storage[k]["rows"], storage[k]["bytes"], _size(storage[k]["bytes"])] for k in kinds],
        [storage],
        footer=f"run {args.run}: {_size(storage['total_bytes'])} in all",
    )
    return 0


def cmd_download(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        if args.what == "best":
            content = json.dumps(api.best(args.run), indent=2).encode()
            default = f"run-{args.run}-best.json"
        elif args.what == "history":
            content = api.export(args.run, args.format)
            default = f"run-{args.run}-history.{args.format}"
        elif args.what == "recording":
            content = json.dumps(api.recording(args.run)).encode()
            default = f"run-{args.run}-recording.json"
        else:
            content = api.model(args.run).encode()
            default = f"run-{args.run}.xml"
    if args.output == "-":
        sys.stdout.buffer.write(content)
        return 0
    path = Path(args.output or default)
    path.write_bytes(content)
    say(path)
    return 0


def register(sub: Any) -> None:
    def client_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--url", help=f"the API (default $GAITLAB_URL or {DEFAULT_URL})")
        p.add_argument(
            "--token", help="an API token (default $GAITLAB_TOKEN, else the local admin's)"
        )

    def run_id(p: argparse.ArgumentParser) -> None:
        p.add_argument("run", type=positive_int, help="the run's id")

    p = sub.add_parser("presets", help="list the presets")
    add_format_options(p)
    p.set_defaults(func=cmd_presets)

    p = sub.add_parser("templates", help="list the templates of staged runs")
    add_format_options(p)
    client_options(p)
    p.set_defaults(func=cmd_templates)

    p = sub.add_parser("submit", help="submit a run; prints its id")
    p.add_argument("--preset")
    p.add_argument(
        "--template",
        help="a staged run's template (`gaitlab templates`); --set applies to every stage",
    )
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a run option (JSON value)")
    p.add_argument("--file", help="a JSON file of run options")
    p.add_argument("--watch", action="store_true", help="then watch it")
    g = p.add_argument_group("the world every stage is optimized in (docs/api.md, `world`)")
    g.add_argument(
        "--push",
        action="append",
        default=[],
        metavar=PUSH_SYNTAX,
        help="a push from TIME for DURATION s of force (FX, FY, FZ) N on BODY (default torso), "
        "in the heading frame (forward, left, up; default) or the world frame; repeatable",
    )
    g.add_argument("--slope", type=finite_float, metavar="DEG", help="the ground's slope, uphill +")
    g.add_argument(
        "--slope-start",
        type=finite_float,
        metavar="M",
        help="the slope starts M metres ahead, after level ground (default: from the start)",
    )
    g.add_argument(
        "--terrain-roughness",
        type=finite_float,
        metavar="M",
        help="uneven ground: SD of the heights",
    )
    g.add_argument("--terrain-seed", type=nonnegative_int, metavar="N", help="default 0")
    g.add_argument(
        "--sensor-noise", type=finite_float, metavar="SD", help="on the feedback signals"
    )
    g.add_argument("--motor-noise", type=finite_float, metavar="SD", help="on the excitations")
    g.add_argument("--noise-seed", type=nonnegative_int, metavar="N", help="default 0")
    client_options(p)
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("runs", help="list runs")
    p.add_argument("--state", action="append", choices=STATES)
    p.add_argument("--preset")
    p.add_argument("--owner")
    p.add_argument("--tag", action="append", help="runs with this tag (again: with each)")
    p.add_argument("--search", help="words found in the name, notes or tags")
    p.add_argument(
        "--archived",
        nargs="?",
        const="include",
        default="exclude",
        choices=["include", "only"],
        help="list archived runs too (or, with `only`, alone)",
    )
    p.add_argument(
        "--sort",
        default="-created_at",
        help="a key of GET /api/runs' sort, e.g. -human_likeness, best_cost, -mean_speed "
        "(a leading '-' sorts descending)",
    )
    p.add_argument("--limit", type=positive_int, default=20)
    add_format_options(p)
    client_options(p)
    p.set_defaults(func=cmd_runs)

    p = sub.add_parser(
        "compare", help="runs side by side: their best gaits and the settings that differ"
    )
    p.add_argument("runs", nargs="+", type=positive_int, metavar="RUN", help="2 to 8 run ids")
    p.add_argument("--json", action="store_true", help="the API's answer (GET /api/compare)")
    client_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "speeds",
        help="cost of transport, stride length and frequency against speed: the library, "
        "these runs, and a person's",
    )
    p.add_argument("runs", nargs="*", type=positive_int, metavar="RUN", help="0 to 8 run ids")
    p.add_argument("--json", action="store_true", help="the API's answer (GET /api/speeds)")
    client_options(p)
    p.set_defaults(func=cmd_speeds)

    p = sub.add_parser(
        "export",
        help="a run's recorded best gait as an OpenSim file: joint angles (.mot) or muscle "
        "activations (.sto); a controller file (FILE.json) is replayed here instead",
    )
    p.add_argument("run", type=positive_int, metavar="RUN", help="the run's id, or FILE.json")
    p.add_argument("--format", choices=["mot", "sto"], required=True)
    p.add_argument(
        "--generation", type=nonnegative_int, help="a recorded generation (default: the latest)"
    )
    p.add_argument("--out", help="file to write ('-' for stdout; default run-ID.FORMAT)")
    client_options(p)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("watch", help="a live progress bar of a run")
    run_id(p)
    client_options(p)
    p.set_defaults(func=cmd_watch)

    for name in ("pause", "resume", "cancel"):
        p = sub.add_parser(name, help=f"{name} a run")
        run_id(p)
        client_options(p)
        p.set_defaults(func=_action(name))

    p = sub.add_parser("rename", help="rename a run")
    run_id(p)
    p.add_argument("name")
    client_options(p)
    p.set_defaults(func=cmd_rename)

    p = sub.add_parser("tag", help="add or remove a run's tags; prints them")
    run_id(p)
    p.add_argument("--add", action="append", metavar="TAG")
    p.add_argument("--remove", action="append", metavar="TAG")
    client_options(p)
    p.set_defaults(func=cmd_tag)

    p = sub.add_parser("notes", help="print a run's notes (Markdown), or store them from FILE")
    run_id(p)
    p.add_argument("--file", help="the new notes ('-' for stdin)")
    client_options(p)
    p.set_defaults(func=cmd_notes)

    p = sub.add_parser("archive", help="archive a run (hidden from `gaitlab runs` by default)")
    run_id(p)
    p.add_argument("--undo", action="store_true", help="unarchive it")
    client_options(p)
    p.set_defaults(func=cmd_archive)

    p = sub.add_parser(
        "delete", help="delete a run and all its history (a run still going is cancelled first)"
    )
    run_id(p)
    p.add_argument("--yes", action="store_true", help="do not ask")
    client_options(p)
    p.set_defaults(func=cmd_delete)

    p = sub.add_parser("storage", help="what a run's rows take in the database")
    run_id(p)
    add_format_options(p)
    client_options(p)
    p.set_defaults(func=cmd_storage)

    p = sub.add_parser(
        "download", help="download a run's best parameters, history, recording or model"
    )
    run_id(p)
    p.add_argument("--what", choices=["best", "history", "recording", "model"], default="best")
    p.add_argument("--format", choices=["csv", "json"], default="csv", help="for --what history")
    p.add_argument("-o", "--output", help="file to write ('-' for stdout)")
    client_options(p)
    p.set_defaults(func=cmd_download)
