"""One cost evaluation: a rollout of the simulation, made safe for an optimizer.

``evaluate_candidate`` never raises: a candidate whose rollout raises, or whose cost is not
finite, gets ``penalty_cost(duration)`` and the reason in ``Evaluation.error``, so the
generation goes on.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from worker.optimize.simconfig import ConfigLike, as_sim_config, config_duration

logger = logging.getLogger("gaitlab.optimize")

#: Cost given to a candidate whose rollout failed (for rollouts up to 50 s of simulated time).
PENALTY_COST = 1e6


def penalty_cost(duration_s: float | None) -> float:
    """The finite cost of a failed candidate: never better than any rollout that ran.

    A rollout that falls at once scores K_fall = 100 at every 10 ms evaluation instant, i.e.
    1e4 per simulated second (MODEL.md §5); the penalty is at least twice that, and at least
    ``PENALTY_COST``.
    """
    if duration_s is None or not math.isfinite(duration_s):
        return PENALTY_COST
    return max(PENALTY_COST, 2.0e4 * float(duration_s))


def json_safe(value: Any) -> Any:
    """Numbers, lists and dicts as JSON can hold them (non-finite floats become None)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    try:  # numpy scalars and arrays
        import numpy as np

        if isinstance(value, np.generic):
            return json_safe(value.item())
        if isinstance(value, np.ndarray):
            return json_safe(value.tolist())
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    return str(value)


@dataclass
class Evaluation:
    """The outcome of one candidate's rollout.

    ``cost`` is always finite; ``error`` is None for a rollout that ran, else the reason the
    candidate got the penalty cost. ``wall_time_s`` is how long the evaluation took.
    """

    cost: float
    breakdown: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    wall_time_s: float = 0.0

    @property
    def failed(self) -> bool:
        return self.error is not None

    def to_dict(self) -> dict[str, Any]:
        return {
            "cost": float(self.cost),
            "breakdown": json_safe(self.breakdown),
            "metrics": json_safe(self.metrics),
            "error": self.error,
            "wall_time_s": float(self.wall_time_s),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Evaluation:
        return cls(
            cost=float(data["cost"]),
            breakdown={
                str(k): float(v) for k, v in (data.get("breakdown") or {}).items() if v is not None
            },
            metrics=dict(data.get("metrics") or {}),
            error=data.get("error"),
            wall_time_s=float(data.get("wall_time_s") or 0.0),
        )

    @classmethod
    def failure(cls, reason: str, duration_s: float | None, wall_time_s: float = 0.0) -> Evaluation:
        return cls(cost=penalty_cost(duration_s), error=reason, wall_time_s=wall_time_s)


def evaluate_candidate(config: ConfigLike, values: Mapping[str, float]) -> Evaluation:
    """Simulate ``values`` under ``config`` (a SimConfig or its dict) and return its cost.

    Never raises (short of KeyboardInterrupt): see the module docstring.
    """
    from worker.sim import simulate

    start = time.perf_counter()
    duration = config_duration(config)
    try:
        sim_config = as_sim_config(config)
        duration = float(sim_config.duration)
        result = simulate(dict(values), sim_config)
        cost = float(result.cost)
    except Exception as exc:  # any failure of one candidate must not stop the run
        reason = f"{type(exc).__name__}: {exc}"
        logger.warning("candidate failed, penalty cost given: %s", reason)
        return Evaluation.failure(reason, duration, time.perf_counter() - start)
    elapsed = time.perf_counter() - start
    if not math.isfinite(cost):
        reason = f"non-finite cost {cost!r}"
        logger.warning("candidate failed, penalty cost given: %s", reason)
        return Evaluation.failure(reason, duration, elapsed)
    breakdown = {str(k): float(v) for k, v in dict(result.breakdown).items()}
    return Evaluation(
        cost=cost,
        breakdown=json_safe(breakdown),
        metrics=json_safe(dict(result.metrics)),
        error=None,
        wall_time_s=elapsed,
    )
