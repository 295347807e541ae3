"""A rollout's configuration, and the presets users start from."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from catalogue.choices import DEFAULT_EFFORT, DEFAULT_OBJECTIVE, EFFORTS, GAITS, OBJECTIVES
from catalogue.presets import PRESETS as PRESET_CATALOGUE

# The names a configuration takes (and what each means, in a line) are the catalogue's; the
# objectives' reasons are written there (catalogue/choices.py).

#: Model revisions (docs/model.md, "Model revisions"). 1: the model as first built (the gait
#: library's controllers were made on it). 2: Geyer & Herr's velocity-dependent soft joint stops
#: at their angles, with the hard ranges only as a last guard; SIMBICON's swing-thigh target as
#: a balance feedback on the speed error, capped to a physiological range; the fibres' work
#: terms of the metabolic rate charged for the work the joints receive (1/ρ times the fibre's,
#: Geyer & Herr's geometry); the PD servos' positive work charged to the metabolic effort and
#: their full torque (kp and kd parts) to the torque effort.
MODELS = (1, 2)

#: Default weight of the effort term. The metabolic effort is a cost of transport in J/(kg·m)
#: (about 3–5 for a human-like gait); with weight 1 a 10 s rollout's effort is of the order of
#: a few missed velocity targets, so it shapes the gait without outweighing not falling or the
#: target speed. The two baselines are scaled to the same order (see objective.py).
DEFAULT_W_EFFORT = 1.0


class ConfigError(ValueError):
    """A configuration that cannot be simulated; the message names the field."""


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
        num("stature", 1.0, 2.3)
        num("mass", 30.0, 200.0)
        num("timestep", 0.0001, 0.002)
        num("heading", -math.pi, math.pi)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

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
