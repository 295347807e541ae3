"""Averages over the gait cycle: each signal resampled from one heel strike to the next heel
strike of the same leg (0–100 %, 101 samples), then mean and SD over the strides."""

from __future__ import annotations

import numpy as np

from .muscles import MUSCLES

N_SAMPLES = 101
#: How far the gait lab's pelvis frame (built on the ASIS and PSIS markers) is pitched forward of
#: the model's pelvis frame, whose vertical axis runs from the hip joints up the spine: the
#: Bovi et al. 2011 bands' cycle-mean pelvis tilt, −9.0° (anterior), for a trunk held upright.
#: The lab's hip flexion is the thigh against that frame, so the model's hip reads this much
#: more flexed and its pelvis this much more anteriorly tilted in the lab's convention (the
#: ``*_lab_deg`` signals, which are what the bands are compared with; docs/model.md).
LAB_PELVIS_PITCH_DEG = 9.0


def _side_signals(traj: dict, side: str, mass: float | None) -> dict[str, np.ndarray]:
    s = side[0]
    j = traj["joint_angles_deg"]
    sign = 1.0 if side == "right" else -1.0  # pelvis list/rotation: + toward the leg shown
    out = {
        "hip_flexion_deg": np.asarray(j[f"hip_flexion_{s}"]),
        "knee_flexion_deg": np.asarray(j[f"knee_flexion_{s}"]),
        "ankle_dorsiflexion_deg": np.asarray(j[f"ankle_dorsiflexion_{s}"]),
        "pelvis_tilt_deg": np.asarray(j["pelvis_tilt"]),
        "hip_flexion_lab_deg": np.asarray(j[f"hip_flexion_{s}"]) + LAB_PELVIS_PITCH_DEG,
        "pelvis_tilt_lab_deg": np.asarray(j["pelvis_tilt"]) - LAB_PELVIS_PITCH_DEG,
        "pelvis_list_deg": -sign * np.asarray(j["pelvis_list"]),
        "pelvis_rotation_deg": sign * np.asarray(j["pelvis_rotation"]),
        "grf_vertical_bw": np.asarray(traj["grf_bw"][f"{side}_vertical"]),
    }
    moments = traj.get("joint_moments_nm")
    if moments is not None and mass:
        # extension (hip, knee) and plantarflexion (ankle) positive, per kg, as in gait labs
        for joint, key in (
            ("hip", "hip_flexion"),
            ("knee", "knee_flexion"),
            ("ankle", "ankle_dorsiflexion"),
        ):
            out[f"{joint}_moment_nm_kg"] = -np.asarray(moments[f"{key}_{s}"]) / mass
    if "com" in traj:
        out["com_z_m"] = np.asarray(traj["com"]["z"])
    mus = traj["muscles"]
    for m in MUSCLES:
        out[f"activation_{m}"] = np.asarray(mus["activation"][f"{m}_{s}"])
        out[f"metabolic_power_{m}"] = np.asarray(mus["metabolic_power"][f"{m}_{s}"])
    return out


def gait_cycle_averages(
    traj: dict, heel_strikes: dict[str, list[float]], mass: float | None = None
) -> dict:
    """{"left"|"right": {signal: {"mean": [...], "sd": [...]}, "strides": n}}.

    The first stride of each leg is left out when there are three or more (the start's
    transient); a leg with no complete stride gets "strides": 0 and no signals.
    """
    t = np.asarray(traj["time"])
    phase = np.linspace(0.0, 1.0, N_SAMPLES)
    out: dict = {}
    for side in ("left", "right"):
        hs = [h for h in heel_strikes.get(side, []) if h <= t[-1]]
        strides = list(zip(hs[:-1], hs[1:], strict=False))
        if len(strides) >= 3:
            strides = strides[1:]
        entry: dict = {"strides": len(strides)}
        if strides:
            sig = _side_signals(traj, side, mass)
            for name, y in sig.items():
                curves = np.array([np.interp(a + phase * (b - a), t, y) for a, b in strides])
                entry[name] = {
                    "mean": np.round(curves.mean(axis=0), 5).tolist(),
                    "sd": np.round(curves.std(axis=0), 5).tolist(),
                }
        out[side] = entry
    return out
