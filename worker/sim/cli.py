"""`gaitlab simulate` and `gaitlab model export`: one rollout, and the compiled model as MJCF."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from catalogue.world import PUSH_SYNTAX, parse_push


class _Parser(argparse.ArgumentParser):
    """Bad input: one line on stderr and exit status 2."""

    def error(self, message: str):  # pragma: no cover - exercised through main
        sys.stderr.write(f"gaitlab {self.prog.split()[-1]}: {message}\n")
        raise SystemExit(2)


def _fail(cmd: str, message: str) -> int:
    sys.stderr.write(f"gaitlab {cmd}: {message}\n")
    return 2


def name_values(flag: str, items: list[str]) -> dict[str, float]:
    """`NAME=NUMBER` options as a mapping; ValueError naming the flag for a malformed one."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise ValueError(f"{flag}: expected NAME=NUMBER, got {item!r}") from None
    return out


def simulate_main(argv: list[str]) -> int:
    from . import EFFORTS, PRESETS, ConfigError, ParamError, param_space, simulate
    from .config import MODELS

    p = _Parser(prog="gaitlab simulate", description="Run one rollout and print its cost.")
    p.add_argument(
        "--preset",
        help=f"one of: {', '.join(PRESETS)}; default: the controller's own configuration when "
        "--params is a controller file (its preset, model, body and world), else walk-1.25",
    )
    p.add_argument(
        "--params",
        type=Path,
        help="parameter set (JSON): a controller file or {name: value}; default: the preset's",
    )
    p.add_argument(
        "--model",
        type=int,
        choices=MODELS,
        help="model revision (docs/model.md); default: the controller's, else the preset's",
    )
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument("--effort", choices=EFFORTS)
    p.add_argument("--target-speed", type=float)
    p.add_argument("--record", type=Path, help="write the recorded trajectories (JSON) here")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    g = p.add_argument_group("perturbations (docs/model.md, Perturbations)")
    g.add_argument(
        "--push",
        action="append",
        default=[],
        metavar=PUSH_SYNTAX,
        help="a push from T for DUR s of force (FX, FY, FZ) N on BODY (default torso), in the "
        "heading frame (forward, left, up; default) or the world frame; repeatable",
    )
    g.add_argument("--slope", type=float, help="ground slope along the heading [deg], uphill +")
    g.add_argument(
        "--slope-start",
        type=float,
        metavar="M",
        help="the slope starts M metres ahead, after level ground (default: from the start)",
    )
    g.add_argument(
        "--strength",
        action="append",
        default=[],
        metavar="MUSCLE_OR_GROUP=FACTOR",
        help="a factor on F0, e.g. SOL=0.8, GAS_l=0.5, plantarflexors=0.8, all=1.1; repeatable",
    )
    g.add_argument("--extra-mass-torso", type=float, help="kg added to the torso")
    g.add_argument("--extra-mass-legs", type=float, help="kg added to each leg")
    g.add_argument("--sensor-noise", type=float, help="SD of the feedback signals' noise")
    g.add_argument("--motor-noise", type=float, help="SD of the excitations' noise")
    g.add_argument("--noise-seed", type=int)
    g.add_argument("--terrain-roughness", type=float, help="SD of the uneven ground [m]")
    g.add_argument("--terrain-seed", type=int)
    g.add_argument("--mass", type=float, help="body mass [kg]")
    g.add_argument("--stature", type=float, help="stature [m]")
    g.add_argument("--timestep", type=float, help="physics step [s]")
    a = p.parse_args(argv)
    if a.preset is not None and a.preset not in PRESETS:
        return _fail("simulate", f"--preset: unknown preset {a.preset!r}")
    changes: dict = {}
    if a.model is not None:
        changes["model"] = a.model
    if a.duration is not None:
        changes["duration"] = a.duration
    if a.effort:
        changes["effort"] = a.effort
    if a.target_speed is not None:
        changes["target_speed"] = a.target_speed
    if a.record:
        changes["record"] = True
    try:
        if a.push:
            changes["pushes"] = [parse_push(x) for x in a.push]
        if a.strength:
            changes["strength"] = name_values("--strength", a.strength)
    except ValueError as e:
        return _fail("simulate", str(e))
    for flag, field in (
        ("slope", "slope_deg"),
        ("slope_start", "slope_start_m"),
        ("extra_mass_torso", "extra_mass_torso"),
        ("extra_mass_legs", "extra_mass_legs"),
        ("sensor_noise", "sensor_noise"),
        ("motor_noise", "motor_noise"),
        ("noise_seed", "noise_seed"),
        ("terrain_roughness", "terrain_roughness"),
        ("terrain_seed", "terrain_seed"),
        ("mass", "mass"),
        ("stature", "stature"),
        ("timestep", "timestep"),
    ):
        if getattr(a, flag) is not None:
            changes[field] = getattr(a, flag)
    try:
        values, base = _values_and_config(a.params, a.preset)
        config = base.replace(**changes)
        if values is None:
            values = param_space(config).initial
        result = simulate(values, config)
    except (ConfigError, ParamError) as e:
        return _fail("simulate", str(e))
    out = result.to_dict()
    if a.record:
        a.record.write_text(
            json.dumps({k: out[k] for k in ("trajectories", "gait_cycle", "events", "metrics")})
        )
        out.pop("trajectories")
        out.pop("gait_cycle")
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    con = Console()
    t = Table(
        title=f"{a.preset or (a.params.stem if a.params else 'walk-1.25')}: cost {result.cost:.3f}"
    )
    t.add_column("term")
    t.add_column("value", justify="right")
    for k, v in result.breakdown.items():
        t.add_row(k, f"{v:.4g}")
    con.print(t)
    m = Table(title="metrics")
    m.add_column("metric")
    m.add_column("value", justify="right")
    for k, v in result.metrics.items():
        m.add_row(k, "–" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v)))
    con.print(m)
    return 0


def _values_and_config(params: Path | None, preset: str | None) -> tuple[Any, Any]:
    """The values to replay (None: the preset's) and the configuration to replay them in.

    A controller file replays in its own configuration (preset, model, body, world) when no
    --preset is given; with one, in that preset's, on the controller's model revision (the body
    its values were made for). A bare {name: value} file, or none, replays in the preset's
    (walk-1.25 by default)."""
    from catalogue.controllers import ControllerError, parameter_values, read_json
    from worker.optimize.library import Controller

    from . import PRESETS, ParamError

    if params is None:
        return None, PRESETS[preset or "walk-1.25"].config
    try:
        values, metadata = parameter_values(read_json(params), str(params))
        if "preset" not in metadata and "config" not in metadata:
            return values, PRESETS[preset or "walk-1.25"].config
        controller = Controller(name=params.stem, values=values, metadata=metadata)
        own = controller.config()
    except ControllerError as exc:
        raise ParamError(f"--params: {exc}") from exc
    if preset is None:
        return values, own
    return values, PRESETS[preset].config.replace(model=own.model)


def model_main(argv: list[str]) -> int:
    from .body import export_mjcf
    from .config import MODELS

    p = _Parser(prog="gaitlab model", description="The compiled model.")
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export", help="write the compiled model as MJCF")
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--planar", action="store_true")
    e.add_argument("--stature", type=float, default=1.75)
    e.add_argument("--mass", type=float, default=72.0)
    e.add_argument(
        "--model", type=int, choices=MODELS, default=1, help="model revision (docs/model.md)"
    )
    a = p.parse_args(argv)
    try:
        xml = export_mjcf(a.stature, a.mass, a.planar, a.model)
    except ValueError as err:
        return _fail("model", str(err))
    a.out.write_text(xml)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(simulate_main(sys.argv[1:]))
