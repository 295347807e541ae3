"""Restarts of one curriculum stage: IPOP and BIPOP schedules for CMA-ES.

A stage with restarts runs CMA-ES several times from the same start (the previous stage's
best), each run a fresh ``Optimization`` with its own population size, step size, generation
count and seed, and keeps the run whose best cost is lowest. The schedules follow the two
restart strategies of the CMA-ES literature:

- **IPOP** (Auger & Hansen 2005, "A restart CMA evolution strategy with increasing population
  size"): run r has population λ₀ · 2^r and the stage's σ₀, for the stage's generations. A
  larger population smooths a rugged cost and finds wider basins, at twice the evaluations.
- **BIPOP** (Hansen 2009, "Benchmarking a BI-population CMA-ES on the BBOB-2009 function
  testbed"): after the first run, two regimes take turns, each restart going to the regime that
  has used fewer evaluations so far. The large regime is IPOP's (population doubling at each
  of its runs, σ₀). The small regime draws U ~ U(0, 1) and runs with σ₀ · 10^(−2U) and a
  population ⌊λ₀ · (λ_L / (2 λ₀))^(U²)⌋ (at least λ₀), λ_L the large regime's latest
  population, for as many generations as keep its evaluations within half of the large
  regime's latest run (at most the stage's generations): local searches near the start at the
  price of one large run between them.

The schedule is a pure function of the stage and its seed: the same command gives the same
runs. Each run is seeded ``seed + 1000 · r`` (run 0 with the stage's own seed, so a stage with
restarts begins exactly as the same stage without them).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

STRATEGIES = ("ipop", "bipop")
#: the most restarts a stage may ask for (IPOP's 10th restart evaluates 1024 λ₀ a generation)
MAX_RESTARTS = 10
#: seed offset between runs of one stage
RUN_SEED_STRIDE = 1000


@dataclass(frozen=True)
class Restarts:
    """How a stage restarts: ``strategy`` (ipop or bipop) and ``count`` runs after the first."""

    strategy: str
    count: int

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"restarts: unknown strategy {self.strategy!r} (ipop or bipop)")
        if not 1 <= self.count <= MAX_RESTARTS:
            raise ValueError(f"restarts: count must be 1–{MAX_RESTARTS}, got {self.count}")

    @property
    def spec(self) -> str:
        return f"{self.strategy}{self.count}"

    @classmethod
    def parse(cls, text: str) -> Restarts:
        """``ipop3`` or ``bipop4``: the strategy and the number of restarts."""
        m = re.fullmatch(r"(ipop|bipop)(\d+)", text.strip())
        if m is None:
            raise ValueError(f"restarts: {text!r} is not ipopN or bipopN (N restarts, 1–10)")
        return cls(m.group(1), int(m.group(2)))


@dataclass(frozen=True)
class Run:
    """One CMA-ES run of a stage."""

    index: int
    regime: str  # "default" (run 0), "large" or "small"
    popsize: int
    sigma: float
    generations: int
    seed: int

    @property
    def evaluations(self) -> int:
        return self.popsize * self.generations


def schedule(
    restarts: Restarts | None, popsize: int, sigma: float, generations: int, seed: int
) -> list[Run]:
    """The runs of a stage: its own run first, then ``restarts.count`` restarts."""
    runs = [Run(0, "default", popsize, sigma, generations, seed)]
    if restarts is None:
        return runs
    rng = np.random.RandomState(seed % 2**32)
    large_popsize = popsize
    budget = {"large": runs[0].evaluations, "small": 0}
    last_large_evaluations = runs[0].evaluations
    for r in range(1, restarts.count + 1):
        run_seed = (seed + RUN_SEED_STRIDE * r) % 2**32
        if restarts.strategy == "ipop" or budget["small"] >= budget["large"]:
            large_popsize *= 2
            run = Run(r, "large", large_popsize, sigma, generations, run_seed)
            last_large_evaluations = run.evaluations
            budget["large"] += run.evaluations
        else:
            u = float(rng.uniform())
            lam = max(popsize, math.floor(popsize * (large_popsize / (2 * popsize)) ** (u * u)))
            gens = max(1, min(generations, last_large_evaluations // (2 * lam)))
            run = Run(r, "small", lam, sigma * 10 ** (-2 * u), gens, run_seed)
            budget["small"] += run.evaluations
        runs.append(run)
    return runs
