"""Passive joint stops of the sagittal hip, knee and ankle (the muscle-driven joints).

Model 1: beyond a limit a linear spring of 0.3 N·m per degree (Geyer & Herr 2010's stiffness)
pushes back, with a constant damping while the joint moves further into the violated range;
limits `SOFT_LIMITS`.

Model 2 (Geyer & Herr 2010's form and angles): τ = c·Δφ·max(0, 1 + Δφ̇/ω_max), c = 0.3 N·m/°,
ω_max = 1°/s, Δφ the violation and Δφ̇ its rate into the limit: a stop that dissipates and does
not bounce, and that pushes back hardest while the joint is driven into it. Limits
`GEYER_LIMITS`: hip extension −50°, knee 5° of flexion (the knee may not straighten fully under
the stop), ankle −40° to +20°; the upper hip and knee limits are the joint table's.

Model 8: the ankle's dorsiflexion limit at a loaded ankle's range, `DORSIFLEXION_LIMIT` (30°)
instead of Geyer's 20°, a walking model's: a runner's stance ankle dorsiflexes 20–25° (docs/model.md,
"Revision 8"); its hard guard moves out with it (`guard_ranges_deg`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

DEG = np.pi / 180.0
SOFT_LIMIT_K = 0.3 * 180.0 / np.pi  # 0.3 N·m per degree (Geyer & Herr 2010), in N·m/rad
SOFT_LIMIT_D = 1.0  # N·m·s/rad of damping inside the violated range [ours] (model 1)
OMEGA_MAX = 1.0 * DEG  # rad/s: the stop's reference rate (Geyer & Herr 2010) (model 2)
SOFT_LIMITS = np.array(
    [
        # lower, upper (rad) for hip flexion, knee flexion, ankle dorsiflexion [ours where Geyer
        # is silent: the hip's]
        [-0.5236, 2.0944],
        [0.0, 2.618],
        [-0.698, 0.349],
    ]
)
GEYER_LIMITS = np.array(
    [
        [-50.0 * DEG, 120.0 * DEG],  # hip: Geyer's φ ≤ 230°; upper as model 1 [ours]
        [5.0 * DEG, 165.0 * DEG],  # knee: Geyer's φ ≤ 175°; upper from Table 2
        [-40.0 * DEG, 20.0 * DEG],  # ankle: Geyer's 70°–130°
    ]
)
#: the first revision whose ankle may dorsiflex to DORSIFLEXION_LIMIT before its stop pushes back
WIDE_DORSIFLEXION_FROM = 8
DORSIFLEXION_LIMIT = 30.0 * DEG
#: the limits of revisions 2–7 (index 0, Geyer's) and from WIDE_DORSIFLEXION_FROM on (index 1)
REVISION_LIMITS = np.stack([GEYER_LIMITS, GEYER_LIMITS])
REVISION_LIMITS[1, 2, 1] = DORSIFLEXION_LIMIT
#: Model 2's hard MuJoCo ranges of the sagittal joints (deg): a last guard well beyond the soft
#: stops, which must carry no load in normal gait.
GUARD_RANGES_DEG = {
    "hip_flexion": (-70.0, 165.0),
    "knee_flexion": (-20.0, 170.0),
    "ankle_dorsiflexion": (-55.0, 35.0),
}


def guard_ranges_deg(model: int) -> dict[str, tuple[float, float]]:
    """The hard ranges (deg) of a model revision from 2 on: each as far beyond its soft stop as
    revision 2's is beyond Geyer's."""
    ranges = dict(GUARD_RANGES_DEG)
    if model >= WIDE_DORSIFLEXION_FROM:
        lo, hi = ranges["ankle_dorsiflexion"]
        ranges["ankle_dorsiflexion"] = (
            lo,
            hi + math.degrees(DORSIFLEXION_LIMIT - GEYER_LIMITS[2, 1]),
        )
    return ranges


@njit(cache=True)
def stop_torque(j, q, dq):
    """Model 1's stop torque on sagittal joint j (0 hip, 1 knee, 2 ankle) at angle q, rate dq."""
    if q < SOFT_LIMITS[j, 0]:
        return SOFT_LIMIT_K * (SOFT_LIMITS[j, 0] - q) - SOFT_LIMIT_D * min(dq, 0.0)
    if q > SOFT_LIMITS[j, 1]:
        return -SOFT_LIMIT_K * (q - SOFT_LIMITS[j, 1]) - SOFT_LIMIT_D * max(dq, 0.0)
    return 0.0


@njit(cache=True)
def geyer_stop_torque(j, q, dq, wide=False):
    """Model 2's stop torque: c·Δφ·max(0, 1 + Δφ̇/ω_max), toward the allowed range (Geyer's, or
    with `wide` revision 8's, REVISION_LIMITS)."""
    lo = REVISION_LIMITS[int(wide), j, 0]
    hi = REVISION_LIMITS[int(wide), j, 1]
    if q < lo:
        return SOFT_LIMIT_K * (lo - q) * max(0.0, 1.0 - dq / OMEGA_MAX)
    if q > hi:
        return -SOFT_LIMIT_K * (q - hi) * max(0.0, 1.0 + dq / OMEGA_MAX)
    return 0.0


@njit(cache=True)
def joint_stop(model, j, q, dq):
    """The stop torque of the given model revision."""
    if model >= 2:
        return geyer_stop_torque(j, q, dq, model >= WIDE_DORSIFLEXION_FROM)
    return stop_torque(j, q, dq)
