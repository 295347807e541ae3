"""A small parameter space with the shape of worker.sim.ParamSpace, for engine-only tests."""

from __future__ import annotations

import numpy as np


class BoxSpace:
    """``n`` free parameters in [-2, 3] starting at 1, plus one fixed parameter."""

    def __init__(self, n: int = 5) -> None:
        self.names = [f"p{i}" for i in range(n)] + ["fixed"]
        self.free = self.names[:-1]
        self.initial = {k: 1.0 for k in self.names}
        self.lower = {k: -2.0 for k in self.names}
        self.upper = {k: 3.0 for k in self.names}

    def to_normalized(self, values: dict[str, float]) -> np.ndarray:
        return np.array(
            [(values[k] - self.initial[k]) / (self.upper[k] - self.lower[k]) for k in self.free]
        )

    def from_normalized(self, z: np.ndarray) -> dict[str, float]:
        out = dict(self.initial)
        for k, x in zip(self.free, z, strict=True):
            value = self.initial[k] + x * (self.upper[k] - self.lower[k])
            out[k] = float(np.clip(value, self.lower[k], self.upper[k]))
        return out


def sphere(values: dict[str, float]) -> float:
    """Minimum at 2.5 in every free coordinate (inside the bounds)."""
    return float(sum((v - 2.5) ** 2 for k, v in values.items() if k != "fixed"))
