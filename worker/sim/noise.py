"""Gaussian noise for the compiled loop, from a counter-based generator whose state is an array.

The state lives in the rollout (a one-element uint64 array), not in numba's per-thread
generator: a rollout's noise depends on its `noise_seed` only, whatever else runs in the
process and however the rollout is cut into chunks. The generator is SplitMix64 (Steele, Lea
& Flood 2014), its uniforms are turned into normal deviates by Box–Muller.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO53 = 1.0 / 9007199254740992.0


def seed_state(seed: int) -> np.ndarray:
    """The generator's state for a seed (a one-element uint64 array)."""
    return np.array([seed % 2**64], dtype=np.uint64)


@njit(cache=True)
def uniform(state):
    """A uniform deviate in (0, 1); advances `state`."""
    state[0] += _GOLDEN
    z = state[0]
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return (float(z >> _S11) + 0.5) * _TWO53


@njit(cache=True)
def normal(state):
    """A standard normal deviate (Box–Muller); advances `state` by two draws."""
    u1 = uniform(state)
    u2 = uniform(state)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
