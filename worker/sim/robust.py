"""The robust objective: one candidate's cost over K perturbed rollouts.

After Wang, Fleet & Hertzmann (2010), who optimized walking controllers for the expected cost
under noise and perturbations. A generation's K perturbations are drawn once from
(seed, generation): every candidate of the generation is judged on the same K worlds (common
random numbers, so that a candidate does not win by luck of its draw), and each generation
draws fresh ones (so that the optimizer cannot learn K particular worlds). The cost is the mean
over the K rollouts, or a chosen quantile of them (e.g. 0.9: the cost of the worst tenth).

The optimizer uses it through ``worker.optimize.robust`` (``RobustEvaluator``: it draws the
generation's worlds with ``perturbed_configs``, sends every (candidate, world) pair to its
evaluator and pools each candidate's costs with ``robust_cost``).

`worlds` are SimConfigs; `w.to_dict()` / `SimConfig.from_dict` carry them through a task queue.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from catalogue.perturbations import MIX_RANGES, PUSH_DIRECTIONS

from .config import ConfigError, SimConfig, _finite

DIRECTIONS = PUSH_DIRECTIONS


@dataclass(frozen=True)
class PerturbationMix:
    """What a perturbed rollout may meet; each is drawn independently per rollout.

    push_force_n: the push's magnitude is uniform in [lo, hi] N (0, 0: no push); its direction
    one of `push_directions` (sideways: left or right, 3D only), its start uniform in
    `push_window_s` (default: the middle half of the rollout), its length `push_duration_s`.
    slope_deg: the slope is uniform in ±slope_deg; slope_start_m: where it starts, metres ahead
    (0: the world's start; SimConfig.slope_start_m). mass_fraction: the body mass is scaled by
    1 + uniform(±mass_fraction). timesteps: the step is one of these (empty: the config's).
    sensor_noise, motor_noise: the SDs, with a noise seed drawn per rollout.
    """

    push_force_n: tuple[float, float] = (0.0, 0.0)
    push_directions: tuple[str, ...] = DIRECTIONS
    push_window_s: tuple[float, float] | None = None
    push_duration_s: float = 0.1
    slope_deg: float = 0.0
    slope_start_m: float = 0.0
    mass_fraction: float = 0.0
    timesteps: tuple[float, ...] = ()
    sensor_noise: float = 0.0
    motor_noise: float = 0.0

    def __post_init__(self):
        lo, hi = (
            _finite("mix.push_force_n", f, *MIX_RANGES["push_force_n"]) for f in self.push_force_n
        )
        if lo > hi:
            raise ConfigError("mix.push_force_n: lower bound above the upper")
        if not self.push_directions or any(d not in DIRECTIONS for d in self.push_directions):
            raise ConfigError(f"mix.push_directions: expected some of {', '.join(DIRECTIONS)}")
        if self.push_window_s is not None:
            a, b = (
                _finite("mix.push_window_s", t, *MIX_RANGES["push_window_s"])
                for t in self.push_window_s
            )
            if a > b:
                raise ConfigError("mix.push_window_s: start after end")
        _finite("mix.push_duration_s", self.push_duration_s, *MIX_RANGES["push_duration_s"])
        _finite("mix.slope_deg", self.slope_deg, *MIX_RANGES["slope_deg"])
        _finite("mix.slope_start_m", self.slope_start_m, *MIX_RANGES["slope_start_m"])
        _finite("mix.mass_fraction", self.mass_fraction, *MIX_RANGES["mass_fraction"])
        for dt in self.timesteps:
            _finite("mix.timesteps", dt, *MIX_RANGES["timesteps"])
        _finite("mix.sensor_noise", self.sensor_noise, *MIX_RANGES["sensor_noise"])
        _finite("mix.motor_noise", self.motor_noise, *MIX_RANGES["motor_noise"])

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PerturbationMix:
        names = {
            "push_force_n",
            "push_directions",
            "push_window_s",
            "push_duration_s",
            "slope_deg",
            "slope_start_m",
            "mass_fraction",
            "timesteps",
            "sensor_noise",
            "motor_noise",
        }
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"mix.{unknown[0]}: unknown perturbation")
        d = dict(data)
        for key in ("push_force_n", "push_directions", "push_window_s", "timesteps"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)


def perturbed_configs(
    config: SimConfig,
    mix: PerturbationMix,
    k: int,
    *,
    seed: int,
    generation: int,
    stratified: bool = False,
    stream: int = 0,
) -> list[SimConfig]:
    """The K perturbed worlds of one generation: the same for every candidate of it (common
    random numbers), fresh for each generation. Deterministic in (seed, generation). Drawn on
    `config`'s own world (a run's `world`): a drawn push acts besides its pushes, a drawn
    slope is around its slope, a drawn noise replaces its noise (a noise the mix leaves at 0
    keeps the config's); on an unperturbed config they are the drawn ones alone.

    `stratified`: the push force, the slope and the mass are each drawn one world in each of
    k equal parts of their range, the parts dealt to the worlds in a random order of their own
    (a Latin hypercube): K = 4 slopes of ±4° are one in each of [−4, −2), [−2, 0), [0, 2),
    [2, 4] instead of four independent draws that may all fall on one side. The other draws,
    and the worlds' order of them, are as without it.

    `stream`: 0 for a generation's worlds; another number draws worlds that no generation
    meets (a selection's held-out worlds, ``worker.optimize.robust.held_out_worlds``)."""
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 1000:
        raise ConfigError(f"k: expected an integer in [1, 1000], got {k!r}")
    if generation < 0 or seed < 0 or stream < 0:
        raise ConfigError("seed: seed, generation and stream must not be negative")
    # stream 0 is the generations' own entropy; any other a separate one
    rng = np.random.default_rng(
        [seed, generation] if stream == 0 else [seed, generation, 2, stream]
    )
    # every rollout draws every quantity, used or not: a world's push stays the same when the
    # mix gains a slope, and the worlds of two mixes share what they have in common
    directions = [d for d in mix.push_directions if not (config.planar and d == "sideways")]
    window = mix.push_window_s or (0.25 * config.duration, 0.75 * config.duration)
    parts: dict[str, np.ndarray] = {}
    if stratified:  # each quantity's part of its range, per world (a stream of their own)
        deal = np.random.default_rng(
            [seed, generation, 1] if stream == 0 else [seed, generation, 3, stream]
        )
        parts = {name: deal.permutation(k) for name in ("force", "slope", "mass")}

    def draw(name: str, i: int, lo: float, hi: float) -> float:
        """uniform(lo, hi), or within world i's part of it: one draw from `rng` either way."""
        if not stratified:
            return float(rng.uniform(lo, hi))
        return float(lo + (hi - lo) * (parts[name][i] + rng.random()) / k)

    out = []
    for i in range(k):
        changes: dict[str, Any] = {}
        lo, hi = mix.push_force_n
        force = draw("force", i, lo, hi)
        direction = directions[int(rng.integers(len(directions)))] if directions else None
        start = float(rng.uniform(*window))
        side = 1.0 if rng.random() < 0.5 else -1.0
        if hi > 0.0 and direction is not None and force > 0.0:
            f = {
                "forward": (force, 0.0, 0.0),
                "backward": (-force, 0.0, 0.0),
                "sideways": (0.0, side * force, 0.0),
            }[direction]
            push = {"time": start, "duration": mix.push_duration_s, "force": list(f)}
            changes["pushes"] = [*config.pushes, push]  # besides the world's own
        slope = draw("slope", i, -mix.slope_deg, mix.slope_deg)
        if mix.slope_deg > 0.0:
            changes["slope_deg"] = config.slope_deg + slope  # around the world's slope
            if mix.slope_start_m > 0.0:  # where the mix's slopes start, else the world's
                changes["slope_start_m"] = mix.slope_start_m
        scale = 1.0 + draw("mass", i, -mix.mass_fraction, mix.mass_fraction)
        if mix.mass_fraction > 0.0:
            changes["mass"] = config.mass * scale
        pick = int(rng.integers(max(1, len(mix.timesteps))))
        if mix.timesteps:
            changes["timestep"] = float(mix.timesteps[pick])
        noise_seed = int(rng.integers(2**62))
        if mix.sensor_noise > 0.0 or mix.motor_noise > 0.0:  # the mix's noise, else the world's
            changes.update(
                sensor_noise=mix.sensor_noise or config.sensor_noise,
                motor_noise=mix.motor_noise or config.motor_noise,
                noise_seed=noise_seed,
            )
        out.append(config.replace(**changes))
    return out


def robust_cost(costs: Sequence[float], quantile: float | None = None) -> float:
    """The mean of the rollouts' costs, or their `quantile` (linear interpolation)."""
    if not costs:
        raise ConfigError("costs: no rollouts")
    if quantile is None:
        return float(np.mean(costs))
    _finite("quantile", quantile, 0.0, 1.0)
    return float(np.quantile(np.asarray(costs, dtype=float), quantile))


__all__ = [
    "PerturbationMix",
    "perturbed_configs",
    "robust_cost",
]
