"""Passive joint stops of the sagittal hip, knee and ankle (the muscle-driven joints).

Today's form: beyond a limit a linear spring of 0.3 N·m per degree (Geyer & Herr 2010's
stiffness) pushes back, with a constant damping while the joint moves further into the
violated range; the limits are in `SOFT_LIMITS` (hip flexion, knee flexion, ankle
dorsiflexion, rad).
"""

from __future__ import annotations

import numpy as np
from numba import njit

SOFT_LIMIT_K = 0.3 * 180.0 / np.pi  # 0.3 N·m per degree (Geyer & Herr 2010)
SOFT_LIMIT_D = 1.0  # N·m·s/rad of damping inside the violated range [ours]
SOFT_LIMITS = np.array(
    [
        # lower, upper (rad) for hip flexion, knee flexion, ankle dorsiflexion [ours where Geyer
        # is silent: the hip's]
        [-0.5236, 2.0944],
        [0.0, 2.618],
        [-0.698, 0.349],
    ]
)


@njit(cache=True)
def stop_torque(j, q, dq):
    """The stop's torque on sagittal joint j (0 hip, 1 knee, 2 ankle) at angle q, rate dq."""
    if q < SOFT_LIMITS[j, 0]:
        return SOFT_LIMIT_K * (SOFT_LIMITS[j, 0] - q) - SOFT_LIMIT_D * min(dq, 0.0)
    if q > SOFT_LIMITS[j, 1]:
        return -SOFT_LIMIT_K * (q - SOFT_LIMITS[j, 1]) - SOFT_LIMIT_D * max(dq, 0.0)
    return 0.0
