"""Warm starts: begin an optimization from any parameter set.

A parameter set may come from a preset (its initial values), a controller file or a run's
``best.json``, a run directory (its ``best.json``), or a flat JSON object ``{name: value}``.
It may belong to another configuration: another target speed, a shorter rollout, or the planar
model. ``adapt_values`` maps it onto the target space by parameter name: parameters the target
space lacks are dropped, parameters the source lacks (the 3D-only ones when starting 3D from a
planar set) keep the target space's initial values, except those a later model revision added
(`catalogue.parameters.INHERITS`): they take the value of the parameter they inherit from, so
that a controller made before them starts where it walked (revision 5's knee gains take the
shared K_sp and D_sp).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from catalogue.controllers import ControllerError, parameter_values, read_json
from catalogue.parameters import fill_inherited
from worker.optimize.engine import SpaceLike, _as_mapping


class WarmStartError(ValueError):
    """A parameter set that cannot be read or shares nothing with the target space."""


@dataclass
class ParameterSet:
    values: dict[str, float]
    source: str
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass
class WarmStart:
    """A parameter set mapped onto a space: the values, and which names came from where."""

    values: dict[str, float]
    taken: list[str]
    dropped: list[str]
    defaulted: list[str]


def load_parameter_set(source: str) -> ParameterSet:
    """Read a parameter set from a preset name, a JSON file or a run directory."""
    from worker.sim import PRESETS, param_space

    path = Path(source)
    if not path.exists() and source in PRESETS:
        initial = param_space(PRESETS[source].config).initial
        return ParameterSet(dict(initial), f"preset {source}", {"preset": source})
    if path.is_dir():
        path = path / "best.json"
    if not path.is_file():
        raise WarmStartError(f"{source}: no preset, JSON file or run directory of that name")
    try:
        values, metadata = parameter_values(read_json(path), str(path))
    except ControllerError as exc:
        raise WarmStartError(str(exc)) from exc
    return ParameterSet(values, str(path), metadata)


def adapt_values(values: Mapping[str, float], space: SpaceLike) -> WarmStart:
    """Map ``values`` onto ``space`` by name, clipping to its bounds (see module docstring)."""
    names = [str(n) for n in space.names]
    initial = _as_mapping(space, "initial")
    lower, upper = _as_mapping(space, "lower"), _as_mapping(space, "upper")
    taken = [n for n in names if n in values]
    if not taken:
        raise WarmStartError("the parameter set shares no parameter with the target space")
    adapted = dict(initial)
    for name in taken:
        value = float(values[name])
        adapted[name] = min(max(value, lower.get(name, value)), upper.get(name, value))
    fill_inherited(adapted, values)
    return WarmStart(
        values=adapted,
        taken=taken,
        dropped=sorted(set(values) - set(names)),
        defaulted=[n for n in names if n not in values],
    )
