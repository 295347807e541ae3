"""The controller's parameter space: every parameter by name, with its initial value, bounds,
and whether CMA-ES may change it (supplement §5 and Table 2).

CMA-ES sees only the free parameters, each normalised to its bounds' width, so that one step
size means the same in every coordinate: z = (x - x0) / (upper - lower) * SCALE.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

PI = math.pi


class ParamError(ValueError):
    """A parameter set that does not fit the space; the message names the parameter."""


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

    def initial(self, gait: str) -> float:
        return self.run if (gait == "run" and self.run is not None) else self.walk


def _p(name, walk, lower, upper, free=True, run=None, planar=True, doc=""):
    return ParamDef(name, float(walk), float(lower), float(upper), free, run, planar, doc)


# Order matters: the compiled controller reads parameters by index (see INDEX below).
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
)

INDEX = {d.name: i for i, d in enumerate(DEFINITIONS)}
#: The same indices as an IntEnum, which the compiled controller reads as constants.
PIdx = IntEnum("PIdx", INDEX)
N_PARAMS = len(DEFINITIONS)
#: Normalised step: z = SCALE (x − x0) / (upper − lower); σ0 = 0.3 moves a parameter by about
#: 3 % of its range, which keeps a working reflex gait in reach of the first generations.
SCALE = 10.0


class ParamSpace:
    """The parameters of one configuration (gait and planar/3D): names, bounds, free set."""

    def __init__(self, gait: str = "walk", planar: bool = False):
        self.gait = gait
        self.planar = planar
        self.defs = [d for d in DEFINITIONS if d.planar or not planar]
        self.names = [d.name for d in self.defs]
        self.initial = {d.name: d.initial(gait) for d in self.defs}
        self.lower = {d.name: d.lower for d in self.defs}
        self.upper = {d.name: d.upper for d in self.defs}
        self.free = [d.name for d in self.defs if d.free]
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
        return out

    def vector(self, values: Mapping[str, float]) -> np.ndarray:
        """All parameters (of every definition, in INDEX order) as the compiled code reads them."""
        v = self.validate(values)
        full = np.array([d.initial(self.gait) for d in DEFINITIONS])
        for name, x in v.items():
            full[INDEX[name]] = x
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
    """The space of a SimConfig (its gait decides initial values, `planar` the names)."""
    return ParamSpace(config.gait, config.planar)


def load_params(path: str | Path) -> dict[str, float]:
    """A parameter set from JSON: either {"values": {...}, ...} (a controller) or {name: value}."""
    data = json.loads(Path(path).read_text())
    if isinstance(data, dict) and "values" in data and isinstance(data["values"], dict):
        data = data["values"]
    if not isinstance(data, dict):
        raise ParamError(f"{path}: expected a JSON object of parameter values")
    return {str(k): v for k, v in data.items()}


def save_params(path: str | Path, values: Mapping[str, float], **metadata) -> None:
    Path(path).write_text(
        json.dumps({"values": dict(values), "metadata": metadata}, indent=2, sort_keys=False) + "\n"
    )
