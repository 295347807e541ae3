"""The robust objective's options as a run stores them: K perturbed worlds a candidate and what
they may hold (``worker.sim.robust.PerturbationMix``), with the ranges the API, the command
lines and the simulation share, and the one check of them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from catalogue.bodies import check_number

PUSH_DIRECTIONS = ("forward", "backward", "sideways")
MIN_ROBUST_K = 1
MAX_ROBUST_K = 64
QUANTILE_RANGE = (0.0, 1.0)  # None: the mean
DEFAULT_NOMINAL = True  # world 0 unperturbed
#: the mix's numeric fields and their ranges
MIX_RANGES: dict[str, tuple[float, float]] = {
    "push_force_n": (0.0, 5000.0),  # each of [lo, hi]
    "push_window_s": (0.0, 120.0),  # each of [start, end]
    "push_duration_s": (1e-3, 10.0),
    "slope_deg": (0.0, 20.0),
    "slope_start_m": (0.0, 50.0),  # where the drawn slopes start, as world.slope_start_m
    "mass_fraction": (0.0, 0.5),
    "timesteps": (0.0001, 0.002),  # each
    "sensor_noise": (0.0, 1.0),
    "motor_noise": (0.0, 1.0),
}
MIX_FIELDS = (*MIX_RANGES, "push_directions")
#: the mix's fields given as [low, high] and as a list of numbers (the others: one number)
MIX_PAIRS = ("push_force_n", "push_window_s")
MIX_LISTS = ("timesteps",)
#: what a perturbed world holds for a field the mix leaves out (worker.sim.robust.PerturbationMix;
#: a push window of None is the middle half of the rollout)
MIX_DEFAULTS: dict[str, Any] = {
    "push_force_n": (0.0, 0.0),
    "push_window_s": None,
    "push_duration_s": 0.1,
    "slope_deg": 0.0,
    "slope_start_m": 0.0,
    "mass_fraction": 0.0,
    "timesteps": (),
    "sensor_noise": 0.0,
    "motor_noise": 0.0,
    "push_directions": PUSH_DIRECTIONS,
}
#: the label and unit of each field of the mix, as a form shows it
MIX_LABELS: dict[str, tuple[str, str]] = {
    "push_force_n": ("Push force", "N"),
    "push_window_s": ("Push start window", "s"),
    "push_duration_s": ("Push duration", "s"),
    "slope_deg": ("Slope, either way", "deg"),
    "slope_start_m": ("Slopes start ahead", "m"),
    "mass_fraction": ("Body mass change, either way", "fraction"),
    "timesteps": ("Time steps", "s"),
    "sensor_noise": ("Sensor noise", "SD"),
    "motor_noise": ("Motor noise", "SD"),
    "push_directions": ("Push directions", ""),
}
ROBUST_FIELDS = ("k", "mix", "quantile", "nominal", "stratified")


def _pair(field: str, value: Any, lo: float, hi: float) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"{field}: expected [low, high]")
    a, b = (check_number(field, v, lo, hi) for v in value)
    if a > b:
        raise ValueError(f"{field}: the first value is above the second")
    return [a, b]


def check_mix(mix: Mapping[str, Any], prefix: str = "mix.") -> dict[str, Any]:
    """A perturbation mix, checked (only the fields given); ValueError names the field."""
    out: dict[str, Any] = {}
    for field, value in mix.items():
        name = f"{prefix}{field}"
        if field not in MIX_FIELDS:
            raise ValueError(f"{name}: unknown perturbation; choose from {', '.join(MIX_FIELDS)}")
        if field == "push_directions":
            if (
                not isinstance(value, list | tuple)
                or not value
                or any(d not in PUSH_DIRECTIONS for d in value)
            ):
                raise ValueError(f"{name}: expected some of {', '.join(PUSH_DIRECTIONS)}")
            out[field] = list(value)
        elif field in ("push_force_n", "push_window_s"):
            out[field] = _pair(name, value, *MIX_RANGES[field])
        elif field == "timesteps":
            if not isinstance(value, list | tuple):
                raise ValueError(f"{name}: expected a list of time steps in s")
            out[field] = [check_number(name, v, *MIX_RANGES[field]) for v in value]
        else:
            out[field] = check_number(name, value, *MIX_RANGES[field])
    return out


def check_robust(robust: Mapping[str, Any], prefix: str = "robust.") -> dict[str, Any]:
    """The robust objective's options, checked and filled in (quantile None: the mean; nominal:
    world 0 unperturbed; stratified: the drawn worlds' slope, push force and mass spread over
    their ranges, one world in each equal part); ValueError names the field."""
    unknown = sorted(set(robust) - set(ROBUST_FIELDS))
    if unknown:
        raise ValueError(
            f"{prefix}{unknown[0]}: unknown field; choose from {', '.join(ROBUST_FIELDS)}"
        )
    k = robust.get("k")
    if isinstance(k, bool) or not isinstance(k, int) or not MIN_ROBUST_K <= k <= MAX_ROBUST_K:
        raise ValueError(
            f"{prefix}k: expected an integer in [{MIN_ROBUST_K}, {MAX_ROBUST_K}], got {k!r}"
        )
    quantile = robust.get("quantile")
    if quantile is not None:
        quantile = check_number(f"{prefix}quantile", quantile, *QUANTILE_RANGE)
    nominal = robust.get("nominal", DEFAULT_NOMINAL)
    if not isinstance(nominal, bool):
        raise ValueError(f"{prefix}nominal: expected true or false")
    stratified = robust.get("stratified", False)
    if not isinstance(stratified, bool):
        raise ValueError(f"{prefix}stratified: expected true or false")
    mix = robust.get("mix") or {}
    if not isinstance(mix, Mapping):
        raise ValueError(f"{prefix}mix: expected an object")
    out = {
        "k": k,
        "mix": check_mix(mix, f"{prefix}mix."),
        "quantile": quantile,
        "nominal": nominal,
    }
    if stratified:  # stored only when on: the runs made before it read as they were
        out["stratified"] = True
    return out


__all__ = [
    "DEFAULT_NOMINAL",
    "MAX_ROBUST_K",
    "MIN_ROBUST_K",
    "MIX_DEFAULTS",
    "MIX_FIELDS",
    "MIX_LABELS",
    "MIX_LISTS",
    "MIX_PAIRS",
    "MIX_RANGES",
    "PUSH_DIRECTIONS",
    "QUANTILE_RANGE",
    "ROBUST_FIELDS",
    "check_mix",
    "check_robust",
]
