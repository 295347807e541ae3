"""The controller's parameters as plain data: every parameter by name, with its initial value
for walking (and for running where it differs), its bounds, whether CMA-ES may change it, and
whether the planar model has it (supplement §5 and Table 2).

`worker.sim.params.ParamSpace` builds the numeric space CMA-ES searches from these; the API
checks a run's `free` list against `PARAMETER_NAMES`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

PI = math.pi


@dataclass(frozen=True)
class ParamDef:
    name: str
    walk: float
    lower: float
    upper: float
    free: bool = True
    run: float | None = None  # initial value for running, where it differs
    planar: bool = True  # present in the planar model
    doc: str = ""
    #: the first model revision whose controller reads it (before it the parameter is in the
    #: files and the space but not free, and the controller reads ``inherits``' value instead)
    since: int = 1
    #: where a parameter set lacks it (a file made before it existed): take this parameter's
    #: value, so that an older controller moves the same on every revision
    inherits: str | None = None

    def initial(self, gait: str) -> float:
        return self.run if (gait == "run" and self.run is not None) else self.walk


def _p(
    name: str,
    walk: float,
    lower: float,
    upper: float,
    free: bool = True,
    run: float | None = None,
    planar: bool = True,
    doc: str = "",
    since: int = 1,
    inherits: str | None = None,
) -> ParamDef:
    return ParamDef(
        name, float(walk), float(lower), float(upper), free, run, planar, doc, since, inherits
    )


# Order matters: the compiled controller reads parameters by index (worker.sim.params.INDEX).
DEFINITIONS: tuple[ParamDef, ...] = (
    # Initial state (Table 2, shaded cells).
    _p("init_speed", 1.3, 0.0, 6.0, run=3.05, doc="root forward velocity (m/s)"),
    _p("init_pitch_deg", 5.0, -20.0, 30.0, doc="trunk forward lean (deg)"),
    _p("init_hip_flexion_l_deg", 40.0, -30.0, 70.0),
    _p("init_hip_flexion_r_deg", 5.0, -30.0, 70.0),
    _p("init_knee_flexion_l_deg", 5.0, 0.0, 90.0),
    _p("init_knee_flexion_r_deg", 5.0, 0.0, 90.0),
    _p("init_ankle_dorsiflexion_l_deg", 0.0, -40.0, 25.0),
    _p("init_ankle_dorsiflexion_r_deg", 5.0, -40.0, 25.0),
    # Pre-stimulations (supplement §5).
    _p("p_SOL", 0.01, 0.01, 0.5),
    _p("p_TA", 0.01, 0.01, 0.5),
    _p("p_GAS", 0.01, 0.01, 0.5),
    _p("p_VAS", 0.08, 0.01, 0.5),
    _p("p_HAM", 0.05, 0.01, 0.5),
    _p("p_RF", 0.01, 0.01, 0.5),
    _p("p_GLU", 0.05, 0.01, 0.5),
    _p("p_HFL", 0.05, 0.01, 0.5),
    # Positive force feedback gains.
    _p("G_SOL", 1.2, 0.0, 5.0, run=2.4),
    _p("G_SOL_TA", 0.4, 0.0, 5.0),
    _p("G_GAS", 1.1, 0.0, 5.0, run=2.2),
    _p("G_VAS", 1.2, 0.0, 5.0),
    _p("G_HAM", 0.65, 0.0, 5.0),
    _p("G_GLU", 0.5, 0.0, 5.0),
    # Positive length feedback gains and offsets.
    _p("G_TA", 1.1, 0.0, 10.0),
    _p("H_TA", 0.72, 0.3, 1.3),
    _p("G_HFL", 0.5, 0.0, 10.0),
    _p("H_HFL", 0.65, 0.3, 1.3),
    _p("G_HAM_HFL", 4.0, 0.0, 20.0),
    _p("H_HAM_HFL", 0.85, 0.3, 1.5),
    # Stance trunk balance (muscle PD on GLU, HFL, HAM) and the swing lean term.
    _p("K_trunk", 1.91, 0.0, 10.0),
    _p("D_trunk", 0.2, 0.0, 3.0),
    _p("theta_ref", 0.105, -0.3, 0.5, doc="upper-body lean target (rad)"),
    _p("k_lean", 1.15, 0.0, 10.0),
    # VAS knee-overextension inhibition.
    _p("k_knee_overext", 2.0, 0.0, 10.0),
    _p(
        "theta_knee_overext",
        PI - 2.97,
        0.0,
        0.6,
        doc="knee flexion below which VAS is inhibited (rad)",
    ),
    # Swing initiation.
    _p("s_RF", 0.01, 0.0, 1.0),
    _p("s_VAS", 1.0, 0.0, 5.0),
    _p("s_GLU", 0.25, 0.0, 1.0),
    _p("s_HFL", 0.25, 0.0, 1.0),
    _p("d_SI", 0.4, -0.5, 1.0, doc="COM past the stance ankle, in leg lengths"),
    # Stance preparation muscle PD and its SIMBICON-style target.
    _p("K_sp", 1.0, 0.0, 10.0),
    _p("D_sp", 0.2, 0.0, 3.0),
    _p("hip_target_sp", PI - 2.8, -0.5, 1.2, doc="swing thigh angle from vertical (rad)"),
    _p("knee_target_sp", PI - 3.0, 0.0, 1.2, doc="knee flexion (rad)"),
    _p("c_d_sp", 0.5, -2.0, 2.0),
    _p("c_v_sp", 0.2, -2.0, 2.0),
    _p("d_SP", -0.15, -0.6, 0.6, doc="swing ankle ahead of the COM (m)"),
    # Coronal and transverse hips (3D only).
    _p("c_d_cor", 0.2, -2.0, 2.0, planar=False),
    _p("c_v_cor", 0.2, -2.0, 2.0, planar=False),
    _p("a_hip", 0.5, 0.0, 2.0, planar=False),
    # Arm swing.
    _p("elbow_target", 0.17, 0.0, 2.0, run=1.915, doc="elbow flexion target (rad)"),
    _p("arm_coupling", 0.25, -2.0, 2.0, doc="shoulder flexion per opposite hip flexion"),
    # PD servos: stance- and swing-side gains swap at contact changes (Table 2).
    _p("kp_back", 300.0, 0.0, 3000.0),
    _p("kd_back", 30.0, 0.0, 300.0),
    _p("kp_hip_adduction_stance", 1000.0, 0.0, 3000.0, planar=False),
    _p("kd_hip_adduction_stance", 100.0, 0.0, 300.0, planar=False),
    _p("kp_hip_adduction_swing", 1000.0, 0.0, 3000.0, planar=False),
    _p("kd_hip_adduction_swing", 100.0, 0.0, 300.0, planar=False),
    _p("kp_hip_rotation_stance", 1000.0, 0.0, 3000.0, planar=False),
    _p("kd_hip_rotation_stance", 100.0, 0.0, 300.0, planar=False),
    _p("kp_hip_rotation_swing", 1000.0, 0.0, 3000.0, planar=False),
    _p("kd_hip_rotation_swing", 100.0, 0.0, 300.0, planar=False),
    _p("kp_ankle_inversion_stance", 30.0, 0.0, 300.0, planar=False),
    _p("kd_ankle_inversion_stance", 3.0, 0.0, 30.0, planar=False),
    _p("kp_ankle_inversion_swing", 30.0, 0.0, 300.0, planar=False),
    _p("kd_ankle_inversion_swing", 3.0, 0.0, 30.0, planar=False),
    # Fixed PD servos (Table 2, not shaded).
    _p("kp_neck", 100.0, 0.0, 1000.0, free=False),
    _p("kd_neck", 10.0, 0.0, 100.0, free=False),
    _p("kp_shoulder", 30.0, 0.0, 300.0, free=False),
    _p("kd_shoulder", 3.0, 0.0, 30.0, free=False),
    _p("kp_elbow", 30.0, 0.0, 300.0, free=False),
    _p("kd_elbow", 3.0, 0.0, 30.0, free=False),
    _p("kp_toe", 30.0, 0.0, 300.0, free=False),
    # The stance preparation's knee PD gains, the knee's own from revision 5 on (before it the
    # knee shares K_sp and D_sp with the hip; docs/model.md, "Revision 5").
    _p("K_sp_knee", 1.0, 0.0, 10.0, since=5, inherits="K_sp", doc="stance-preparation knee gain"),
    _p("D_sp_knee", 0.2, 0.0, 3.0, since=5, inherits="D_sp", doc="its damping"),
)

#: every parameter's name, in the order the compiled controller reads them
PARAMETER_NAMES: tuple[str, ...] = tuple(d.name for d in DEFINITIONS)
#: the parameters of the 3D model only (the planar model lacks them)
THREE_D_ONLY: frozenset[str] = frozenset(d.name for d in DEFINITIONS if not d.planar)
#: the parameters a later model revision added: name → the first revision that reads it
SINCE: dict[str, int] = {d.name: d.since for d in DEFINITIONS if d.since > 1}
#: name → the parameter whose value it takes where a parameter set lacks it
INHERITS: dict[str, str] = {d.name: d.inherits for d in DEFINITIONS if d.inherits}


def fill_inherited(values: dict[str, float], given: Mapping[str, object]) -> dict[str, float]:
    """``values`` (a complete set built from ``given``) with every parameter that ``given``
    lacks but whose parent it has set to the parent's value in ``values``: a set made before
    the parameter existed moves as it did (revision 5's knee gains take K_sp and D_sp)."""
    for name, parent in INHERITS.items():
        if name in values and name not in given and parent in given:
            values[name] = values[parent]
    return values


def of_revision(values: Mapping[str, float], model: int) -> dict[str, float]:
    """``values`` without the parameters a revision later than ``model`` added (`SINCE`): a set
    made on revision ``model`` never read them (its controller reads the parameters they
    inherit from), so a value stored for one is not part of its gait and must not reach a later
    revision's replay or warm start, where it would replace the inherited value."""
    return {name: value for name, value in values.items() if SINCE.get(name, 1) <= model}


def definitions(planar: bool) -> tuple[ParamDef, ...]:
    """The parameters of the planar or the 3D model, in DEFINITIONS order."""
    return tuple(d for d in DEFINITIONS if d.planar or not planar)
