"""The controller's parameter space: every parameter by name, with its initial value, bounds,
and whether CMA-ES may change it (supplement §5 and Table 2). The definitions are plain data in
the catalogue (`catalogue/parameters.py`); this module builds the numeric space from them.

CMA-ES sees only the free parameters, each normalised to its bounds' width, so that one step
size means the same in every coordinate: z = (x - x0) / (upper - lower) * SCALE.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from enum import IntEnum
from pathlib import Path

import numpy as np

from catalogue.bodies import DEFAULT_MODEL
from catalogue.controllers import ControllerError, load_parameter_values
from catalogue.parameters import DEFINITIONS, PI, ParamDef, definitions, fill_inherited

__all__ = [
    "DEFINITIONS",
    "INDEX",
    "N_PARAMS",
    "PI",
    "SCALE",
    "ParamDef",
    "ParamError",
    "PIdx",
    "ParamSpace",
    "load_params",
    "param_space",
    "save_params",
]


class ParamError(ValueError):
    """A parameter set that does not fit the space; the message names the parameter."""


INDEX = {d.name: i for i, d in enumerate(DEFINITIONS)}
#: The same indices as an IntEnum, which the compiled controller reads as constants.
PIdx = IntEnum("PIdx", INDEX)
N_PARAMS = len(DEFINITIONS)
#: Normalised step: z = SCALE (x − x0) / (upper − lower); σ0 = 0.3 moves a parameter by about
#: 3 % of its range, which keeps a working reflex gait in reach of the first generations.
SCALE = 10.0


class ParamSpace:
    """The parameters of one configuration (gait, planar/3D and model revision): names,
    bounds, free set. A parameter a later revision added (`ParamDef.since`) is in every space's
    names but free only from its revision on; before it the controller reads the parameter it
    inherits from (`vector`)."""

    def __init__(self, gait: str = "walk", planar: bool = False, model: int = DEFAULT_MODEL):
        self.gait = gait
        self.planar = planar
        self.model = model
        self.defs = list(definitions(planar))
        self.names = [d.name for d in self.defs]
        self.initial = {d.name: d.initial(gait) for d in self.defs}
        self.lower = {d.name: d.lower for d in self.defs}
        self.upper = {d.name: d.upper for d in self.defs}
        self.free = [d.name for d in self.defs if d.free and d.since <= model]
        self._free_idx = np.array([self.names.index(n) for n in self.free])
        self._lo = np.array([self.lower[n] for n in self.free])
        self._hi = np.array([self.upper[n] for n in self.free])

    @property
    def n_free(self) -> int:
        return len(self.free)

    def validate(self, values: Mapping[str, float]) -> dict[str, float]:
        """A complete, checked parameter set (missing names take their initial value); raises
        ParamError naming the offending parameter."""
        if not isinstance(values, Mapping):
            raise ParamError(
                f"parameters: expected a mapping of name to number, got {type(values).__name__}"
            )
        out = dict(self.initial)
        known = set(self.names)
        all_known = {d.name for d in DEFINITIONS}
        for name, v in values.items():
            if name not in known:
                if name in all_known and self.planar:
                    continue  # a 3D-only parameter in a planar run: ignored by design
                raise ParamError(f"{name}: unknown parameter")
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ParamError(f"{name}: expected a number, got {v!r}")
            fv = float(v)
            if not math.isfinite(fv):
                raise ParamError(f"{name}: must be finite, got {fv}")
            if not self.lower[name] <= fv <= self.upper[name]:
                raise ParamError(
                    f"{name}: {fv} is outside its bounds [{self.lower[name]}, {self.upper[name]}]"
                )
            out[name] = fv
        return fill_inherited(out, values)

    def vector(self, values: Mapping[str, float]) -> np.ndarray:
        """All parameters (of every definition, in INDEX order) as the compiled code reads them."""
        v = self.validate(values)
        full = np.array([d.initial(self.gait) for d in DEFINITIONS])
        for name, x in v.items():
            full[INDEX[name]] = x
        for d in DEFINITIONS:
            if d.since > self.model and d.inherits is not None:
                full[INDEX[d.name]] = full[INDEX[d.inherits]]  # not this revision's: inherited
        return full

    def to_normalized(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        v = self.validate(values or {})
        x = np.array([v[n] for n in self.free])
        x0 = np.array([self.initial[n] for n in self.free])
        return SCALE * (x - x0) / (self._hi - self._lo)

    def from_normalized(self, z, base: Mapping[str, float] | None = None) -> dict[str, float]:
        """Values for a normalised vector over the free parameters, clipped to the bounds.

        `base` supplies the non-free parameters (and is the origin z = 0 is measured from when
        given, so a warm start is the centre of the search).
        """
        z = np.asarray(z, dtype=float)
        if z.shape != (self.n_free,):
            raise ParamError(
                f"parameters: expected a vector of {self.n_free} free parameters, got shape {z.shape}"
            )
        if not np.all(np.isfinite(z)):
            bad = self.free[int(np.flatnonzero(~np.isfinite(z))[0])]
            raise ParamError(f"{bad}: must be finite")
        x0 = np.array([self.initial[n] for n in self.free])
        x = np.clip(x0 + z * (self._hi - self._lo) / SCALE, self._lo, self._hi)
        out = dict(self.validate(base or {}))
        out.update({n: float(xi) for n, xi in zip(self.free, x, strict=True)})
        return out

    def normalized_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        x0 = np.array([self.initial[n] for n in self.free])
        w = self._hi - self._lo
        return SCALE * (self._lo - x0) / w, SCALE * (self._hi - x0) / w


def param_space(config) -> ParamSpace:
    """The space of a SimConfig (its gait decides initial values, `planar` the names, `model`
    which are free)."""
    return ParamSpace(config.gait, config.planar, getattr(config, "model", DEFAULT_MODEL))


def load_params(path: str | Path) -> dict[str, float]:
    """A parameter set from JSON: either {"values": {...}, ...} (a controller) or {name: value}."""
    try:
        return load_parameter_values(path)
    except ControllerError as exc:
        raise ParamError(str(exc)) from exc


def save_params(path: str | Path, values: Mapping[str, float], **metadata) -> None:
    Path(path).write_text(
        json.dumps({"values": dict(values), "metadata": metadata}, indent=2, sort_keys=False) + "\n"
    )
