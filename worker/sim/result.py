"""What one rollout tells: its cost, the cost's terms, metrics, gait events, recordings."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Result:
    cost: float
    breakdown: dict[str, float]
    metrics: dict[str, Any]
    events: dict[str, dict[str, list[float]]]
    trajectories: dict[str, Any] | None = None
    gait_cycle: dict[str, Any] | None = field(default=None)
    #: human-likeness figures (worker/sim/humanlike.py), with the recording only
    human: dict[str, Any] | None = field(default=None)
    #: the world the rollout ran in, for a replay (worker/sim/world.py), with the recording only
    world: dict[str, Any] | None = field(default=None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe (plain floats, ints, lists, None); `world` only with a recording, so an
        unrecorded result's dict is what it was before recordings told it."""
        out = asdict(self)
        if out["world"] is None:
            del out["world"]
        return out
