"""The world an optimization's rollouts are simulated in: pushes, a slope, uneven ground and
noise, as a service run's `world` (catalogue/world.py) gives them.

``gaitlab optimize`` and the curriculum take them as ``--world-*`` flags (the plain ``--push``,
``--slope``, ``--sensor-noise`` and ``--motor-noise`` are the robust objective's perturbation
mix, drawn afresh each generation; a world flag is the same in every rollout). The world lives
in the run's simulation configuration, so a resumed run keeps it and the reproduce command
carries it (``to_flags``).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from typing import Any

from catalogue.world import PUSH_SYNTAX, WorldError, check_world, world_from_flags

#: (flag, argparse attribute, the world's field) of the numbers
NUMBERS = (
    ("--world-slope", "world_slope", "slope_deg"),
    ("--world-slope-start", "world_slope_start", "slope_start_m"),
    ("--world-sensor-noise", "world_sensor_noise", "sensor_noise"),
    ("--world-motor-noise", "world_motor_noise", "motor_noise"),
    ("--world-noise-seed", "world_noise_seed", "noise_seed"),
)
FLAGS = (
    ("--world-push", "world_push"),
    ("--world-terrain-roughness", "world_terrain_roughness"),
    ("--world-terrain-seed", "world_terrain_seed"),
    *((flag, attr) for flag, attr, _ in NUMBERS),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "the world every rollout is simulated in (docs/api.md, `world`; the same in each)"
    )
    group.add_argument(
        "--world-push",
        action="append",
        metavar=PUSH_SYNTAX,
        help="a push from TIME for DURATION s of force (FX, FY, FZ) N on BODY (default torso), "
        "in the heading frame (forward, left, up; default) or the world frame; repeatable",
    )
    group.add_argument("--world-slope", type=float, metavar="DEG", help="ground slope, uphill +")
    group.add_argument(
        "--world-slope-start",
        type=float,
        metavar="M",
        help="the slope starts M metres ahead, after level ground (default: from the start)",
    )
    group.add_argument(
        "--world-terrain-roughness", type=float, metavar="M", help="uneven ground: SD of heights"
    )
    group.add_argument("--world-terrain-seed", type=int, metavar="N", help="default 0")
    group.add_argument("--world-sensor-noise", type=float, metavar="SD", help="on the feedback")
    group.add_argument("--world-motor-noise", type=float, metavar="SD", help="on the excitations")
    group.add_argument("--world-noise-seed", type=int, metavar="N", help="default 0")


def _flag_of(field: str) -> str:
    """The flag a world field (world.pushes.0.time, world.slope_deg, ...) comes from."""
    parts = field.split(".")
    key = parts[1] if len(parts) > 1 else ""
    if key == "pushes":
        rest = f" {int(parts[2]) + 1}" if len(parts) > 2 and parts[2].isdigit() else ""
        tail = f", {'.'.join(parts[3:])}" if len(parts) > 3 else ""
        return f"--world-push{rest}{tail}"
    if key == "terrain":
        return "--world-terrain-seed" if parts[-1] == "seed" else "--world-terrain-roughness"
    for flag, _attr, name in NUMBERS:
        if key == name:
            return flag
    return field


def from_args(args: argparse.Namespace, durations: Sequence[float]) -> dict[str, Any]:
    """The checked world the flags give ({} without any), every push within each of
    `durations` (the stages' rollouts); ValueError naming the flag (a push by its number)."""
    world = world_from_flags(
        args.world_push or (),
        {field: getattr(args, attr) for _flag, attr, field in NUMBERS},
        args.world_terrain_roughness,
        args.world_terrain_seed,
        push_flag="--world-push",
        number_pushes=True,
        terrain_flags=("--world-terrain-roughness", "--world-terrain-seed"),
    )
    try:
        return check_world(world, durations)
    except WorldError as exc:
        raise ValueError(f"{_flag_of(exc.field)}: {exc.reason}") from None


def to_flags(config: Mapping[str, Any]) -> list[str]:
    """The flags that give a run's configuration its world (for a reproduce command)."""
    out: list[str] = []
    for push in config.get("pushes") or ():
        force = ",".join(f"{float(f):g}" for f in push["force"])
        out += [
            "--world-push",
            f"{float(push['time']):g},{float(push['duration']):g},{force},"
            f"{push.get('body', 'torso')},{push.get('frame', 'heading')}",
        ]
    for flag, _attr, field in NUMBERS:
        value = config.get(field)
        if value:
            out += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if config.get("terrain_roughness"):
        out += ["--world-terrain-roughness", f"{float(config['terrain_roughness']):g}"]
        if config.get("terrain_seed"):
            out += ["--world-terrain-seed", str(int(config["terrain_seed"]))]
    return out


__all__ = ["FLAGS", "add_arguments", "from_args", "to_flags"]
