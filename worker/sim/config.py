"""A rollout's configuration, and the presets users start from."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from catalogue.bodies import (  # noqa: F401  (MODELS and the body's names are read from here too)
    MASS_RANGE_KG,
    MAX_EXTRA_MASS_KG,
    MAX_STRENGTH,
    MIN_STRENGTH,
    MODELS,
    MUSCLE_GROUPS,
    MUSCLE_NAMES,
    STATURE_RANGE_M,
    check_body,
)
from catalogue.choices import DEFAULT_EFFORT, DEFAULT_OBJECTIVE, EFFORTS, GAITS, OBJECTIVES
from catalogue.presets import PRESETS as PRESET_CATALOGUE
from catalogue.world import (
    MAX_PUSH_FORCE_N,
    MOTOR_NOISE_RANGE,
    PUSH_FRAMES,
    ROUGHNESS_RANGE_M,
    SENSOR_NOISE_RANGE,
    SLOPE_RANGE_DEG,
    SLOPE_START_RANGE_M,
)

from .layout import BODY_NAMES

# The names a configuration takes (and what each means, in a line) are the catalogue's; the
# objectives' reasons are written there (catalogue/choices.py).

# Model revisions (catalogue.bodies.MODELS; docs/model.md, "Model revisions"). 1: the model as first built (the gait
#: library's controllers were made on it). 2: Geyer & Herr's velocity-dependent soft joint stops
#: at their angles, with the hard ranges only as a last guard; SIMBICON's swing-thigh target as
#: a balance feedback on the speed error, capped to a physiological range; the fibres' work
#: terms of the metabolic rate charged for the work the joints receive (1/ρ times the fibre's,
#: Geyer & Herr's geometry); the PD servos' positive work charged to the metabolic effort and
#: their full torque (kp and kd parts) to the torque effort. 3: revision 2 with the toes'
#: hinge on the ball cylinder's axis (body.TOE_HINGE_AT_BALL_FROM), so a rising heel rolls the
#: foot over the ball instead of lifting it off the ground. 4: revision 3 with the toes' spring
#: passive (servos.TOE_SPRING_PASSIVE_FROM): its recoil is not charged as servo work. 5:
#: revision 4 with the stance preparation's knee PD on its own gains, K_sp_knee and D_sp_knee
#: (catalogue.parameters, `since`), not the hip's K_sp and D_sp. 6: revision 5 with the leans the
#: reflexes read and the objective charges measured from gravity's vertical
#: (kernel.VESTIBULAR_FROM): on level ground revision 5 bit for bit, on a slope the trunk held
#: upright to gravity rather than square to the ground. 7: revision 6 with the toes' spring
#: stiffening under the toe box's load (servos.WINDLASS_FROM, the plantar fascia's windlass). 8:
#: revision 7 with the ankle's dorsiflexion stop at 30° instead of 20° (stops.WIDE_DORSIFLEXION_FROM),
#: so a running stance no longer leans on it.

#: Default weight of the effort term. The metabolic effort is a cost of transport in J/(kg·m)
#: (about 3–5 for a human-like gait); with weight 1 a 10 s rollout's effort is of the order of
#: a few missed velocity targets, so it shapes the gait without outweighing not falling or the
#: target speed. The two baselines are scaled to the same order (see objective.py).
DEFAULT_W_EFFORT = 1.0


class ConfigError(ValueError):
    """A configuration that cannot be simulated; the message names the field."""


# the perturbations' ranges are the catalogue's (catalogue/world.py), which a run's world is
# checked against too
MAX_PUSH_N = MAX_PUSH_FORCE_N  # |force| of one push [N]
MAX_SLOPE_DEG = SLOPE_RANGE_DEG[1]
MAX_NOISE = max(SENSOR_NOISE_RANGE[1], MOTOR_NOISE_RANGE[1])
MAX_ROUGHNESS_M = ROUGHNESS_RANGE_M[1]


def _finite(name: str, v, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{name}: expected a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise ConfigError(f"{name}: {v} is outside [{lo}, {hi}]")
    return float(v)


@dataclass(frozen=True)
class Push:
    """An external force on one body's centre of mass, from `time` for `duration` seconds.

    `force` [N] is (forward, left, up) in the heading frame (forward along `SimConfig.heading`,
    left across it, up against the floor's normal) or (x, y, z) in the world frame.
    """

    time: float
    duration: float
    force: tuple[float, float, float]
    body: str = "torso"
    frame: str = "heading"

    @classmethod
    def parse(cls, item: Any, name: str) -> Push:
        if isinstance(item, Push):
            p = item
        elif isinstance(item, dict):
            unknown = sorted(set(item) - {"time", "duration", "force", "body", "frame"})
            if unknown:
                raise ConfigError(f"{name}.{unknown[0]}: unknown push field")
            for key in ("time", "duration", "force"):
                if key not in item:
                    raise ConfigError(f"{name}.{key}: missing")
            p = cls(**item)
        else:
            raise ConfigError(
                f"{name}: expected a push (time, duration, force, body), got {item!r}"
            )
        _finite(f"{name}.time", p.time, 0.0, 120.0)
        _finite(f"{name}.duration", p.duration, 1e-6, 120.0)
        force = p.force
        if isinstance(force, (str, bytes)) or not hasattr(force, "__len__") or len(force) != 3:
            raise ConfigError(f"{name}.force: expected three numbers [N], got {force!r}")
        checked = tuple(_finite(f"{name}.force", f, -MAX_PUSH_N, MAX_PUSH_N) for f in force)
        if math.sqrt(sum(f * f for f in checked)) > MAX_PUSH_N:
            raise ConfigError(f"{name}.force: more than {MAX_PUSH_N:g} N")
        if p.body not in BODY_NAMES:
            raise ConfigError(
                f"{name}.body: unknown body {p.body!r}; choose one of {', '.join(BODY_NAMES)}"
            )
        if p.frame not in PUSH_FRAMES:
            raise ConfigError(f"{name}.frame: expected one of {', '.join(PUSH_FRAMES)}")
        return cls(float(p.time), float(p.duration), checked, p.body, p.frame)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        return {
            "time": self.time,
            "duration": self.duration,
            "force": list(self.force),
            "body": self.body,
            "frame": self.frame,
        }


def _strength(value: Any) -> tuple[tuple[str, float], ...]:
    items = value.items() if isinstance(value, dict) else value
    try:
        pairs = [(k, f) for k, f in items]
    except (TypeError, ValueError):
        raise ConfigError(
            f"strength: expected a mapping of muscle or group to factor, got {value!r}"
        ) from None
    out = []
    for key, factor in pairs:  # each pair on its own: a name given twice multiplies
        try:
            checked = check_body({"strength": {key: factor}}, prefix="")
        except ValueError as exc:  # the body's one check (catalogue.bodies), as runs are checked
            raise ConfigError(str(exc)) from None
        out.extend(checked["strength"].items())
    return tuple(sorted(out))


#: The perturbation fields and their defaults (which leave the simulation as it was).
PERTURBATION_DEFAULTS: dict[str, Any] = {
    "pushes": (),
    "slope_deg": 0.0,
    "slope_start_m": 0.0,
    "strength": (),
    "extra_mass_torso": 0.0,
    "extra_mass_legs": 0.0,
    "sensor_noise": 0.0,
    "motor_noise": 0.0,
    "noise_seed": 0,
    "terrain_roughness": 0.0,
    "terrain_seed": 0,
}


@dataclass(frozen=True)
class SimConfig:
    gait: str = "walk"
    target_speed: float = 1.25
    duration: float = 10.0
    effort: str = DEFAULT_EFFORT
    planar: bool = False
    w_effort: float = DEFAULT_W_EFFORT
    stature: float = 1.75
    mass: float = 72.0
    record: bool = False
    stop_on_fall: bool = True
    timestep: float = 0.001
    heading: float = 0.0  # target direction in the ground plane (rad from +x)
    objective: str = DEFAULT_OBJECTIVE
    model: int = 1
    # perturbations (docs/model.md, "Perturbations"); the defaults change nothing
    pushes: tuple[Push, ...] = ()
    slope_deg: float = 0.0  # ground slope along the heading, uphill + (tilted gravity)
    # where the slope starts, metres ahead of the start (0: from the start; > 0: level ground,
    # then over catalogue.world.SLOPE_TRANSITION_M the slope, gravity following the ground
    # under the centre of mass)
    slope_start_m: float = 0.0
    strength: tuple[tuple[str, float], ...] = ()  # (muscle or group, factor on F0) pairs
    extra_mass_torso: float = 0.0  # kg added to the torso
    extra_mass_legs: float = 0.0  # kg added to each leg, over its segments by their mass
    sensor_noise: float = 0.0  # SD of the noise on the delayed feedback signals
    motor_noise: float = 0.0  # SD of the noise on the excitations
    noise_seed: int = 0
    terrain_roughness: float = 0.0  # SD of the uneven ground's heights [m]; 0: the flat floor
    terrain_seed: int = 0

    def __post_init__(self):
        def num(name, lo, hi):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{name}: expected a finite number, got {v!r}")
            if not lo <= v <= hi:
                raise ConfigError(f"{name}: {v} is outside [{lo}, {hi}]")

        if self.gait not in GAITS:
            raise ConfigError(f"gait: expected one of {', '.join(GAITS)}, got {self.gait!r}")
        if self.effort not in EFFORTS:
            raise ConfigError(f"effort: expected one of {', '.join(EFFORTS)}, got {self.effort!r}")
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"objective: expected one of {', '.join(OBJECTIVES)}, got {self.objective!r}"
            )
        if isinstance(self.model, bool) or self.model not in MODELS:
            raise ConfigError(
                f"model: expected one of {', '.join(map(str, MODELS))}, got {self.model!r}"
            )
        num("target_speed", 0.0, 8.0)
        num("duration", 0.05, 120.0)
        num("w_effort", 0.0, 100.0)
        num("stature", *STATURE_RANGE_M)
        num("mass", *MASS_RANGE_KG)
        num("timestep", 0.0001, 0.002)
        num("heading", -math.pi, math.pi)
        pushes = self.pushes
        if isinstance(pushes, (dict, Push)):
            pushes = [pushes]
        if isinstance(pushes, (str, bytes)) or not hasattr(pushes, "__iter__"):
            raise ConfigError(f"pushes: expected a list of pushes, got {pushes!r}")
        object.__setattr__(
            self, "pushes", tuple(Push.parse(p, f"pushes[{i}]") for i, p in enumerate(pushes))
        )
        object.__setattr__(self, "strength", _strength(self.strength))
        num("slope_deg", -MAX_SLOPE_DEG, MAX_SLOPE_DEG)
        num("slope_start_m", *SLOPE_START_RANGE_M)
        num("extra_mass_torso", 0.0, MAX_EXTRA_MASS_KG)
        num("extra_mass_legs", 0.0, MAX_EXTRA_MASS_KG)
        num("sensor_noise", 0.0, MAX_NOISE)
        num("motor_noise", 0.0, MAX_NOISE)
        num("terrain_roughness", 0.0, MAX_ROUGHNESS_M)
        for seed in ("noise_seed", "terrain_seed"):
            v = getattr(self, seed)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**63:
                raise ConfigError(f"{seed}: expected an integer in [0, 2**63), got {v!r}")

    @property
    def perturbed(self) -> bool:
        """Whether any perturbation field differs from its default."""
        return any(getattr(self, k) != v for k, v in PERTURBATION_DEFAULTS.items())

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe; the perturbation fields only where they differ from their defaults, so
        an unperturbed configuration's dict is what it was before they existed."""
        out = asdict(self)
        for key, default in PERTURBATION_DEFAULTS.items():
            if out[key] == default:
                del out[key]
        if "pushes" in out:
            out["pushes"] = [p.to_dict() for p in self.pushes]
        if "strength" in out:
            out["strength"] = dict(self.strength)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown configuration field")
        return cls(**data)

    def replace(self, **changes) -> SimConfig:
        return replace(self, **changes)


@dataclass(frozen=True)
class Preset:
    name: str
    config: SimConfig
    description: str


def _presets() -> dict[str, Preset]:
    """The catalogue's presets, each with its SimConfig."""
    return {
        name: Preset(name, SimConfig(**p.sim_fields()), p.description)
        for name, p in PRESET_CATALOGUE.items()
    }


PRESETS: dict[str, Preset] = _presets()


def preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError(
            f"preset: unknown preset {name!r}; choose one of {', '.join(PRESETS)}"
        ) from None
