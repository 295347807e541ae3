"""The preset catalogue as plain data, so the API can validate runs without importing MuJoCo.

`tests/service/test_boundaries.py` checks that these names and fields match `worker.sim.PRESETS`,
and the objectives `worker.sim.OBJECTIVES`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal, get_args

#: the objectives a run can optimize (worker.sim.config.OBJECTIVES; "paper" is the default)
Objective = Literal["paper", "bootstrap", "paced"]
OBJECTIVES: tuple[str, ...] = get_args(Objective)


@dataclass(frozen=True)
class Preset:
    name: str
    gait: str  # "walk" | "run"
    target_speed: float  # m/s
    duration: float  # s of simulated time per rollout
    effort: str  # "metabolic" | "activation" | "torque"
    planar: bool
    description: str

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def _name(gait: str, speed: float, planar: bool) -> str:
    speed_text = f"{speed:.1f}" if speed == int(speed) else f"{speed:g}"
    return f"{'planar-' if planar else ''}{gait}-{speed_text}"


def _preset(gait: str, speed: float, planar: bool) -> Preset:
    verb = "walking" if gait == "walk" else "running"
    return Preset(
        name=_name(gait, speed, planar),
        gait=gait,
        target_speed=speed,
        duration=10.0,
        effort="metabolic",
        planar=planar,
        description=f"{verb} at {speed:g} m/s, {'planar (sagittal)' if planar else '3D'} model",
    )


PRESETS: dict[str, Preset] = {
    p.name: p
    for gait, speeds in (("walk", (1.0, 1.25, 1.5, 1.75)), ("run", (2.0, 3.0, 4.0, 5.0)))
    for speed in speeds
    for planar in (False, True)
    for p in [_preset(gait, speed, planar)]
}
