"""The presets users start from: a gait at a target speed, planar or 3D.

A preset names the simulation settings that differ between presets; everything else takes
`worker.sim.SimConfig`'s defaults. `worker.sim.PRESETS` builds its SimConfigs from these.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from catalogue.choices import DEFAULT_EFFORT

#: the target speeds (m/s) of the presets of each gait
PRESET_SPEEDS: dict[str, tuple[float, ...]] = {
    "walk": (1.0, 1.25, 1.5, 1.75),
    "run": (2.0, 3.0, 4.0, 5.0),
}
DEFAULT_PRESET = "walk-1.25"
#: s of simulated time per rollout, for every preset
PRESET_DURATION = 10.0


@dataclass(frozen=True)
class Preset:
    name: str
    gait: str  # a name of catalogue.GAITS
    target_speed: float  # m/s
    duration: float  # s of simulated time per rollout
    effort: str  # a name of catalogue.EFFORTS
    planar: bool
    description: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def sim_fields(self) -> dict[str, Any]:
        """The SimConfig fields this preset sets (the others keep their defaults)."""
        return {
            "gait": self.gait,
            "target_speed": self.target_speed,
            "duration": self.duration,
            "effort": self.effort,
            "planar": self.planar,
        }


def preset_name(gait: str, speed: float, planar: bool) -> str:
    """walk-1.0, walk-1.25, planar-run-3.0: one decimal at least."""
    speed_text = f"{speed:.1f}" if speed == int(speed) else f"{speed:g}"
    return f"{'planar-' if planar else ''}{gait}-{speed_text}"


def _preset(gait: str, speed: float, planar: bool) -> Preset:
    verb = "walking" if gait == "walk" else "running"
    return Preset(
        name=preset_name(gait, speed, planar),
        gait=gait,
        target_speed=speed,
        duration=PRESET_DURATION,
        effort=DEFAULT_EFFORT,
        planar=planar,
        description=f"{verb} at {speed:g} m/s, {'planar (sagittal)' if planar else '3D'} model",
    )


PRESETS: dict[str, Preset] = {
    p.name: p
    for gait, speeds in PRESET_SPEEDS.items()
    for speed in speeds
    for planar in (False, True)
    for p in [_preset(gait, speed, planar)]
}
