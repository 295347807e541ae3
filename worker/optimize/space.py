"""A parameter space whose free parameters are a chosen subset of another's.

``worker.sim.ParamSpace`` frees every parameter the model optimizes; a run may free fewer
(the service's ``free`` option, a curriculum stage). ``FreeSubspace(space, names)`` has the
shape the optimizer needs (``names``, ``initial``, ``lower``, ``upper``, ``free``,
``to_normalized``, ``from_normalized``): the same coordinates as ``space`` for the chosen
parameters, the others held at their base values by the optimizer. ``restrict`` gives the
space itself when no subset is asked for.

``carry_over(space, *sources)`` is how a parameter set made on one model starts an
optimization on another, by name: a planar curriculum's result for the 3D model
(``curriculum --preset walk-1.25 --from planar.json``), a service run's planar stage's best for
its 3D stage. The parameters the sources lack (the 3D-only ones) keep their values from the
earlier sources, else the space's initial values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from catalogue.parameters import fill_inherited


class FreeSubspace:
    """``space`` with only ``free`` (a subset of ``space.free``) left free."""

    def __init__(self, space: Any, free: Sequence[str]):
        unknown = [n for n in free if n not in space.free]
        if unknown:
            raise ValueError(f"free: {unknown[0]!r} is not a free parameter of this model")
        if not free:
            raise ValueError("free: name at least one parameter")
        chosen = set(free)
        self.base = space
        self.model = getattr(space, "model", None)  # the revision whose parameters it writes
        self.names = list(space.names)
        self.initial = space.initial
        self.lower = space.lower
        self.upper = space.upper
        self.free = [n for n in space.free if n in chosen]  # in the space's order
        self._idx = [list(space.free).index(n) for n in self.free]

    def to_normalized(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        return np.asarray(self.base.to_normalized(values), dtype=float)[self._idx]

    def from_normalized(self, z: Any) -> dict[str, float]:
        full = np.zeros(len(self.base.free))
        full[self._idx] = np.asarray(z, dtype=float)
        values: dict[str, float] = self.base.from_normalized(full)
        return values


def restrict(space: Any, free: Sequence[str] | None) -> Any:
    """``space`` with only ``free`` left free; ``space`` itself when ``free`` is empty/None."""
    return FreeSubspace(space, free) if free else space


def carry_over(space: Any, *sources: Mapping[str, float] | None) -> dict[str, float]:
    """The start values on ``space`` from parameter sets made on it or on another model: the
    space's initial values, then each source's values, in order, for the parameters the space
    has (a later source wins; a parameter of a source the space lacks is left out). A source
    made before a parameter existed gives it the value of the one it inherits
    (`catalogue.parameters.fill_inherited`)."""
    values = {str(name): float(value) for name, value in dict(space.initial).items()}
    for source in sources:
        given = source or {}
        values.update({k: float(v) for k, v in given.items() if k in values})
        fill_inherited(values, given)
    return values
