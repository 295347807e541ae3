"""Moving a ``worker.sim.SimConfig`` across process and queue boundaries as a plain dict."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

ConfigLike = Any  # a worker.sim.SimConfig or the dict config_to_dict makes of one


def config_to_dict(config: ConfigLike) -> dict[str, Any]:
    """A JSON-safe dict of a SimConfig (or a copy of a dict already)."""
    if isinstance(config, Mapping):
        return dict(config)
    to_dict = getattr(config, "to_dict", None)
    if callable(to_dict):
        return dict(to_dict())
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return dataclasses.asdict(config)
    raise TypeError(f"config: expected a SimConfig or a dict, got {type(config).__name__}")


def as_sim_config(config: ConfigLike) -> Any:
    """The SimConfig for ``config`` (a SimConfig is returned as it is)."""
    from worker.sim import SimConfig

    if isinstance(config, SimConfig):
        return config
    if not isinstance(config, Mapping):
        raise TypeError(f"config: expected a SimConfig or a dict, got {type(config).__name__}")
    from_dict = getattr(SimConfig, "from_dict", None)
    if callable(from_dict):
        return from_dict(dict(config))
    known = {f.name for f in dataclasses.fields(SimConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise ValueError(f"{unknown[0]}: not a simulation setting")
    return SimConfig(**dict(config))


def replace_config(config: ConfigLike, **changes: Any) -> Any:
    """A SimConfig like ``config`` with ``changes`` applied (None values are left out)."""
    changes = {k: v for k, v in changes.items() if v is not None}
    sim_config = as_sim_config(config)
    if not changes:
        return sim_config
    return as_sim_config({**config_to_dict(sim_config), **changes})


def config_duration(config: ConfigLike) -> float | None:
    """The simulated duration in s, read without building a SimConfig."""
    value = (
        config.get("duration") if isinstance(config, Mapping) else getattr(config, "duration", None)
    )
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None
