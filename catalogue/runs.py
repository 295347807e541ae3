"""What a run is configured with and the states it goes through, as plain data.

`RUN_OPTIONS` holds every number a run takes with its range and default: the API builds its
request validation from them (`backend/runs/schemas.py`) and serves them at `GET /api/catalogue`,
from which the dashboard's new-run form takes its limits and defaults, so the two cannot
disagree. A target speed's range depends on the gait (`catalogue.choices.GAIT_CHOICES`); the
option below spans every gait's. The state machine itself (which action leads where) is
`backend/runs/state.py`.
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass
from typing import Any

from catalogue.choices import DEFAULT_OBJECTIVE, GAIT_CHOICES


class RunState(enum.StrEnum):
    QUEUED = "QUEUED"
    RUNNING = "RUNNING"
    PAUSED = "PAUSED"
    # cancelled by its user, its best gait being recorded; CANCELLED once that is stored
    CANCELLING = "CANCELLING"
    COMPLETED = "COMPLETED"
    CANCELLED = "CANCELLED"
    FAILED = "FAILED"


RUN_STATES: tuple[str, ...] = tuple(s.value for s in RunState)
#: the states a run never leaves; the event stream ends after the event of one of these
TERMINAL_STATES: frozenset[RunState] = frozenset(
    {RunState.COMPLETED, RunState.CANCELLED, RunState.FAILED}
)


def is_terminal(state: object) -> bool:
    return isinstance(state, str) and state in TERMINAL_STATES


@dataclass(frozen=True)
class RunOption:
    """A number a run takes: its range (both ends included unless `exclusive_minimum`)."""

    name: str
    label: str
    minimum: float
    maximum: float
    integer: bool = False
    exclusive_minimum: bool = False
    default: float | None = None  # None: the preset's value, or (a seed) chosen at random
    unit: str = ""
    # the default of a warm-started run (from a controller, a run's best or given values),
    # when it differs from `default`
    warm_start_default: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def admits(self, value: float) -> bool:
        low_ok = value > self.minimum if self.exclusive_minimum else value >= self.minimum
        return low_ok and value <= self.maximum and (not self.integer or value == int(value))


_OPTIONS = (
    RunOption(
        "target_speed",
        "Target speed",
        min(g.speed_min for g in GAIT_CHOICES),
        max(g.speed_max for g in GAIT_CHOICES),
        unit="m/s",
    ),
    RunOption("duration", "Simulated duration per rollout", 0.2, 60.0, unit="s"),
    RunOption("popsize", "Population size", 2, 512, integer=True, default=16),
    RunOption("generations", "Generations (maximum)", 1, 100_000, integer=True, default=100),
    # a run started from a working gait explores around it: at σ₀ = 0.3 most of a library
    # gait's offspring fall, and no generation beats the first
    RunOption(
        "sigma0",
        "Initial step size σ₀ (normalized)",
        0.001,
        2.0,
        default=0.3,
        warm_start_default=0.05,
    ),
    RunOption("seed", "Seed", 0, 2**31 - 1, integer=True),
    RunOption("time_budget_s", "Time budget", 0.0, 30 * 86400.0, exclusive_minimum=True, unit="s"),
    RunOption("tolfun", "Cost tolerance", 0.0, 1e6, default=1e-6),
    RunOption(
        "stagnation_generations",
        "Generations without improvement before stopping",
        1,
        100_000,
        integer=True,
        default=30,
    ),
)
RUN_OPTIONS: dict[str, RunOption] = {o.name: o for o in _OPTIONS}

#: a run's configuration where the request leaves a field out (the preset fills the simulation
#: fields, and a seed left out is chosen at random)
RUN_DEFAULTS: dict[str, Any] = {
    "name": "",
    "objective": DEFAULT_OBJECTIVE,
    "popsize": RUN_OPTIONS["popsize"].default,
    "sigma0": RUN_OPTIONS["sigma0"].default,
    "generations": RUN_OPTIONS["generations"].default,
    "time_budget_s": None,
    "tolfun": RUN_OPTIONS["tolfun"].default,
    "stagnation_generations": RUN_OPTIONS["stagnation_generations"].default,
    "free": None,
    "warm_start": None,
}
