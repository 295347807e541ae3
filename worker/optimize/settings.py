"""CMA-ES run settings: population, step size, seed and the stopping rules."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any


class SettingsError(ValueError):
    """A setting is out of range; the message starts with the setting's name."""


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class OptimizerSettings:
    """How one CMA-ES run samples and when it stops.

    ``sigma0`` is the initial step size in the normalised parameter coordinates of
    ``worker.sim.ParamSpace`` (the same in every coordinate). A run stops at the first of:
    ``max_generations`` generations; ``time_budget_s`` seconds of wall time spent in
    generations (summed over resumes); ``stagnation_generations`` generations without the best
    cost improving by more than ``tolfun``; or one of CMA-ES's own criteria (``tolfun`` on the
    range of recent costs, ``tolx`` on the step size, a flat fitness, an ill-conditioned
    covariance).
    """

    popsize: int = 16
    sigma0: float = 0.3
    seed: int = 1
    max_generations: int = 100
    tolfun: float = 1e-6
    tolx: float = 1e-8
    stagnation_generations: int | None = 30
    time_budget_s: float | None = None

    def __post_init__(self) -> None:
        if not _is_int(self.popsize) or self.popsize < 2:
            raise SettingsError(f"popsize: must be an integer >= 2, got {self.popsize!r}")
        if not _is_number(self.sigma0) or not math.isfinite(self.sigma0) or self.sigma0 <= 0:
            raise SettingsError(f"sigma0: must be a finite number > 0, got {self.sigma0!r}")
        if not _is_int(self.seed) or not 0 <= self.seed < 2**32:
            raise SettingsError(f"seed: must be an integer in [0, 2**32), got {self.seed!r}")
        if not _is_int(self.max_generations) or self.max_generations < 1:
            raise SettingsError(
                f"max_generations: must be an integer >= 1, got {self.max_generations!r}"
            )
        for name in ("tolfun", "tolx"):
            value = getattr(self, name)
            if not _is_number(value) or not math.isfinite(value) or value < 0:
                raise SettingsError(f"{name}: must be a finite number >= 0, got {value!r}")
        stagnation = self.stagnation_generations
        if stagnation is not None and (not _is_int(stagnation) or stagnation < 1):
            raise SettingsError(
                f"stagnation_generations: must be an integer >= 1 or None, got {stagnation!r}"
            )
        budget = self.time_budget_s
        if budget is not None and (
            not _is_number(budget) or not math.isfinite(budget) or budget <= 0
        ):
            raise SettingsError(f"time_budget_s: must be a number > 0 or None, got {budget!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OptimizerSettings:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SettingsError(f"{unknown[0]}: not an optimizer setting")
        return cls(**data)
