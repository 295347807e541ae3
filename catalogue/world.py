"""The world a run is optimized and recorded in (its `world` option): a schedule of pushes, the
ground's slope, uneven ground, sensor and motor noise. Their names, ranges and labels, the one
check of them that the API, the command lines and the simulation share, the one parser of a
push given on a command line, and the simulation fields a world sets.

    check_world(world, durations=(3.0, 10.0))   the world, checked and filled in; a WorldError
                                                names the field (world.pushes.0.time)
    sim_fields(world)                           the SimConfig fields it sets (pushes, slope_deg,
                                                slope_start_m, terrain_roughness, terrain_seed, the noises)
    parse_push("6,0.1,0,100,0,pelvis")          a push as a command line gives it

At its defaults (no pushes, level, flat, no noise) a world changes nothing: a run stored
without one walks on the level, unpushed floor (docs/model.md, "Perturbations").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from catalogue.perturbations import MIX_RANGES

#: the bodies a push may act on: every body of the model, in the model's order (the planar and
#: the 3D model have the same); worker/sim/layout.py's BODY_NAMES is this list, and
#: tests/sim/test_perturbations.py checks it against the built models
PUSH_BODIES = (
    "pelvis",
    "torso",
    "head",
    "upper_arm_l",
    "forearm_l",
    "upper_arm_r",
    "forearm_r",
    "thigh_l",
    "shank_l",
    "foot_l",
    "toes_l",
    "thigh_r",
    "shank_r",
    "foot_r",
    "toes_r",
)
DEFAULT_PUSH_BODY = "torso"
#: heading: (forward, left, up) along the walker's heading; world: the world's (x, y, z)
PUSH_FRAMES = ("heading", "world")
DEFAULT_PUSH_FRAME = "heading"
MAX_PUSHES = 20
#: A push's force, its magnitude at most this [N]: the robust objective's and the simulation's
#: cap, about seven body weights of the 72 kg walker for a tenth of a second. Pushes used to
#: test balance are a few hundred newtons; beyond this a push is a collision, not a push.
MAX_PUSH_FORCE_N = MIX_RANGES["push_force_n"][1]
#: when a push starts [s]: from the start, and before the end of every stage's rollout (the
#: run option's longest duration is the bound a request is checked against first)
PUSH_TIME_RANGE_S = (0.0, 60.0)
#: how long a push lasts [s]: the robust objective's range; a push acts for at least one step
PUSH_DURATION_RANGE_S = MIX_RANGES["push_duration_s"]
#: the slope along the heading, uphill + [deg]: the robust objective's ± range
SLOPE_RANGE_DEG = (-MIX_RANGES["slope_deg"][1], MIX_RANGES["slope_deg"][1])
#: where the slope starts, metres ahead of the walker's start along the heading (0: the slope
#: from the start, the walker set on it; > 0: level ground, then the ground turns to the slope
#: over SLOPE_TRANSITION_M, and gravity follows the ground under the centre of mass)
SLOPE_START_RANGE_M = (0.0, 50.0)
#: how far the ground takes to turn from level to the slope [m] (the simulation's constant)
SLOPE_TRANSITION_M = 2.0
#: the SD of the uneven ground's heights [m] (0: the flat floor)
ROUGHNESS_RANGE_M = (0.0, 0.03)
SENSOR_NOISE_RANGE = MIX_RANGES["sensor_noise"]
MOTOR_NOISE_RANGE = MIX_RANGES["motor_noise"]
SEED_RANGE = (0, 2**31 - 1)

#: the world's fields, and a push's and the terrain's
WORLD_FIELDS = (
    "pushes",
    "slope_deg",
    "slope_start_m",
    "terrain",
    "sensor_noise",
    "motor_noise",
    "noise_seed",
)
PUSH_FIELDS = ("time", "duration", "force", "body", "frame")
TERRAIN_FIELDS = ("roughness", "seed")

#: the world's numbers: (minimum, maximum, integer); a push's force is a vector of 3 whose
#: magnitude is at most MAX_PUSH_FORCE_N (each component within ±)
WORLD_RANGES: dict[str, tuple[float, float, bool]] = {
    "slope_deg": (*SLOPE_RANGE_DEG, False),
    "slope_start_m": (*SLOPE_START_RANGE_M, False),
    "sensor_noise": (*SENSOR_NOISE_RANGE, False),
    "motor_noise": (*MOTOR_NOISE_RANGE, False),
    "noise_seed": (*SEED_RANGE, True),
}
PUSH_RANGES: dict[str, tuple[float, float, bool]] = {
    "time": (*PUSH_TIME_RANGE_S, False),
    "duration": (*PUSH_DURATION_RANGE_S, False),
    "force": (-MAX_PUSH_FORCE_N, MAX_PUSH_FORCE_N, False),
}
TERRAIN_RANGES: dict[str, tuple[float, float, bool]] = {
    "roughness": (*ROUGHNESS_RANGE_M, False),
    "seed": (*SEED_RANGE, True),
}
#: the label and unit of each, as a form shows it
WORLD_LABELS: dict[str, tuple[str, str]] = {
    "slope_deg": ("Slope, uphill +", "deg"),
    "slope_start_m": ("Slope starts ahead", "m"),
    "sensor_noise": ("Sensor noise", "SD"),
    "motor_noise": ("Motor noise", "SD"),
    "noise_seed": ("Noise seed", ""),
}
PUSH_LABELS: dict[str, tuple[str, str]] = {
    "time": ("Start", "s"),
    "duration": ("Duration", "s"),
    "force": ("Force", "N"),
    "body": ("Body", ""),
    "frame": ("Frame", ""),
}
TERRAIN_LABELS: dict[str, tuple[str, str]] = {
    "roughness": ("Uneven ground, SD of the heights", "m"),
    "seed": ("Ground seed", ""),
}
FRAME_LABELS = {
    "heading": "heading (forward, left, up)",
    "world": "world (x, y, z)",
}


class WorldError(ValueError):
    """A bad world: `field` is its dotted path (world.pushes.0.time), `reason` says why."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


def _number(field: str, value: Any, lo: float, hi: float, integer: bool = False) -> float | int:
    if integer:
        if isinstance(value, bool) or not isinstance(value, int):
            raise WorldError(field, f"expected an integer, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise WorldError(field, f"expected a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise WorldError(field, f"{_text(value)} is outside [{_text(lo)}, {_text(hi)}]")
    return int(value) if integer else float(value)


def _text(value: float) -> str:
    """A number as a message shows it: an integer whole, another in at most 6 digits."""
    return str(value) if isinstance(value, int) else f"{value:g}"


def _fields(field: str, value: Any, known: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise WorldError(field, "expected an object")
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise WorldError(f"{field}.{unknown[0]}", f"unknown field; choose from {', '.join(known)}")
    return value


def _duration_text(durations: Sequence[float]) -> str:
    return "the rollout" if len(durations) == 1 else "every stage's rollout"


def check_push(
    push: Any, field: str = "world.pushes.0", durations: Sequence[float] = ()
) -> dict[str, Any]:
    """One push, checked and filled in (body torso, frame heading); `durations`: each stage's
    rollout, every one of which the push must start within."""
    push = _fields(field, push, PUSH_FIELDS)
    for key in ("time", "duration", "force"):
        if key not in push:
            raise WorldError(f"{field}.{key}", "missing")
    time = push["time"]
    if isinstance(time, int | float) and not isinstance(time, bool) and time < 0:
        raise WorldError(
            f"{field}.time", f"a push in the past: {time:g} s is before the start (0 s)"
        )
    time = _number(f"{field}.time", time, *PUSH_RANGES["time"])
    for i, duration in enumerate(durations):
        if time >= duration:
            where = "the rollout" if len(durations) == 1 else f"stage {i}'s rollout"
            raise WorldError(
                f"{field}.time",
                f"{time:g} s is not before the end of {where} ({duration:g} s); a push must "
                f"start within {_duration_text(durations)}",
            )
    lo, hi, _ = PUSH_RANGES["duration"]
    length = push["duration"]
    if isinstance(length, int | float) and not isinstance(length, bool) and length <= 0:
        raise WorldError(f"{field}.duration", f"a push must last longer than 0 s, got {length:g}")
    length = _number(f"{field}.duration", length, lo, hi)
    force = push["force"]
    if not isinstance(force, list | tuple) or len(force) != 3:
        raise WorldError(f"{field}.force", f"expected three numbers [N], got {force!r}")
    vector = [_number(f"{field}.force", f, -math.inf, math.inf) for f in force]
    magnitude = math.sqrt(sum(f * f for f in vector))
    if magnitude > MAX_PUSH_FORCE_N:
        raise WorldError(
            f"{field}.force",
            f"{magnitude:g} N is more than {MAX_PUSH_FORCE_N:g} N, the most a push may have",
        )
    body = push.get("body", DEFAULT_PUSH_BODY)
    if body not in PUSH_BODIES:
        raise WorldError(
            f"{field}.body", f"unknown body {body!r}; choose one of {', '.join(PUSH_BODIES)}"
        )
    frame = push.get("frame", DEFAULT_PUSH_FRAME)
    if frame not in PUSH_FRAMES:
        raise WorldError(
            f"{field}.frame", f"unknown frame {frame!r}; choose one of {', '.join(PUSH_FRAMES)}"
        )
    return {"time": time, "duration": length, "force": vector, "body": body, "frame": frame}


def check_world(
    world: Any, durations: Sequence[float] = (), prefix: str = "world"
) -> dict[str, Any]:
    """A world, checked: only the fields given (a push filled in, the terrain's seed 0 when
    left out), an empty world {}. `durations`: each stage's rollout (every push must start
    within each). Raises WorldError naming the field."""
    world = _fields(prefix, world, WORLD_FIELDS)
    out: dict[str, Any] = {}
    for key, value in world.items():
        if value is None:
            continue
        name = f"{prefix}.{key}"
        if key == "pushes":
            if not isinstance(value, list | tuple):
                raise WorldError(name, "expected a list of pushes")
            if len(value) > MAX_PUSHES:
                raise WorldError(name, f"at most {MAX_PUSHES} pushes, got {len(value)}")
            if value:
                out[key] = [check_push(p, f"{name}.{i}", durations) for i, p in enumerate(value)]
        elif key == "terrain":
            terrain = _fields(name, value, TERRAIN_FIELDS)
            if "roughness" not in terrain:
                raise WorldError(f"{name}.roughness", "missing")
            out[key] = {
                "roughness": _number(
                    f"{name}.roughness", terrain["roughness"], *TERRAIN_RANGES["roughness"]
                ),
                "seed": _number(f"{name}.seed", terrain.get("seed", 0), *TERRAIN_RANGES["seed"]),
            }
        else:
            lo, hi, integer = WORLD_RANGES[key]
            if key.endswith("_noise") and isinstance(value, int | float) and value < 0:
                raise WorldError(name, f"a noise's SD cannot be negative, got {value:g}")
            if key == "slope_start_m" and isinstance(value, int | float) and value < 0:
                raise WorldError(
                    name, f"a slope cannot start behind the walker's start, got {value:g} m"
                )
            out[key] = _number(name, value, lo, hi, integer)
    if out.get("slope_start_m") and not out.get("slope_deg"):
        raise WorldError(f"{prefix}.slope_start_m", "where a slope starts needs a slope_deg")
    return out


def check_robust_slope(world: Mapping[str, Any] | None, mix_slope_deg: float) -> None:
    """A robust objective's slopes are drawn around the world's: together within the range."""
    slope = float((world or {}).get("slope_deg") or 0.0)
    reach = abs(slope) + float(mix_slope_deg or 0.0)
    if reach > SLOPE_RANGE_DEG[1]:
        raise WorldError(
            "robust.mix.slope_deg",
            f"around world.slope_deg {slope:g} the perturbed worlds would reach {reach:g}°, "
            f"beyond ±{SLOPE_RANGE_DEG[1]:g}°",
        )


def sim_fields(world: Mapping[str, Any] | None) -> dict[str, Any]:
    """The simulation's fields (worker.sim.SimConfig) a checked world sets; {} for none."""
    if not world:
        return {}
    out: dict[str, Any] = {}
    if world.get("pushes"):
        out["pushes"] = [dict(p, force=list(p["force"])) for p in world["pushes"]]
    for key in ("slope_deg", "slope_start_m", "sensor_noise", "motor_noise", "noise_seed"):
        if world.get(key) is not None:
            out[key] = world[key]
    terrain = world.get("terrain")
    if terrain:
        out["terrain_roughness"] = terrain["roughness"]
        out["terrain_seed"] = int(terrain.get("seed", 0))
    return out


PUSH_SYNTAX = "TIME,DURATION,FX,FY,FZ[,BODY[,FRAME]]"


def parse_push(text: str, flag: str = "--push") -> dict[str, Any]:
    """A push as a command line gives it, TIME,DURATION,FX,FY,FZ[,BODY[,FRAME]] (s, s, N in
    the frame, default torso and heading); ValueError naming the flag. Ranges are checked
    where the push is used (check_push, SimConfig)."""
    parts = [p.strip() for p in text.split(",")]
    if not 5 <= len(parts) <= 7:
        raise ValueError(f"{flag}: expected {PUSH_SYNTAX}, got {text!r}")
    try:
        nums = [float(x) for x in parts[:5]]
        if not all(math.isfinite(x) for x in nums):
            raise ValueError
    except ValueError:
        raise ValueError(
            f"{flag}: expected finite numbers for TIME,DURATION,FX,FY,FZ, got {text!r}"
        ) from None
    push: dict[str, Any] = {"time": nums[0], "duration": nums[1], "force": nums[2:5]}
    if len(parts) > 5:
        push["body"] = parts[5]
    if len(parts) > 6:
        push["frame"] = parts[6]
    return push


def world_from_flags(
    pushes: Sequence[str],
    numbers: Mapping[str, Any],
    roughness: float | None,
    seed: int | None,
    *,
    push_flag: str = "--push",
    number_pushes: bool = False,
    terrain_flags: tuple[str, str] = ("--terrain-roughness", "--terrain-seed"),
) -> dict[str, Any]:
    """The world a command line's flags give, unchecked ({} without any): `pushes` as
    PUSH_SYNTAX texts (an error names `push_flag`, with the push's number when
    `number_pushes`), `numbers` the fields given (None: left out), the terrain's roughness and
    seed (a seed alone is refused). ValueError naming the flag."""
    world: dict[str, Any] = {}
    if pushes:
        world["pushes"] = [
            parse_push(text, f"{push_flag} {i + 1}" if number_pushes else push_flag)
            for i, text in enumerate(pushes)
        ]
    world.update({k: v for k, v in numbers.items() if v is not None})
    if roughness is not None:
        world["terrain"] = {"roughness": roughness, "seed": seed or 0}
    elif seed is not None:
        raise ValueError(f"{terrain_flags[1]}: give {terrain_flags[0]} too")
    return world


__all__ = [
    "world_from_flags",
    "DEFAULT_PUSH_BODY",
    "DEFAULT_PUSH_FRAME",
    "FRAME_LABELS",
    "MAX_PUSHES",
    "MAX_PUSH_FORCE_N",
    "MOTOR_NOISE_RANGE",
    "PUSH_BODIES",
    "PUSH_DURATION_RANGE_S",
    "PUSH_FIELDS",
    "PUSH_FRAMES",
    "PUSH_LABELS",
    "PUSH_RANGES",
    "PUSH_SYNTAX",
    "PUSH_TIME_RANGE_S",
    "ROUGHNESS_RANGE_M",
    "SEED_RANGE",
    "SENSOR_NOISE_RANGE",
    "SLOPE_RANGE_DEG",
    "SLOPE_START_RANGE_M",
    "SLOPE_TRANSITION_M",
    "TERRAIN_FIELDS",
    "TERRAIN_LABELS",
    "TERRAIN_RANGES",
    "WORLD_FIELDS",
    "WORLD_LABELS",
    "WORLD_RANGES",
    "WorldError",
    "check_push",
    "check_robust_slope",
    "check_world",
    "parse_push",
    "sim_fields",
]
