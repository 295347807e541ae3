"""The model revisions and the bodies a run may simulate: the what-if changes (a weaker muscle
or group, another stature or mass, a load on the torso or the legs), their names and ranges, and
the one check of a body change that the API, the command lines and the simulation share."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: The model revisions (docs/model.md, "Model revisions"); a controller names the one it was made on.
MODELS = (1, 2, 3, 4, 5, 6, 7, 8)
DEFAULT_MODEL = 1
#: each revision in a line (docs/model.md, "Model revisions", gives the evidence)
MODEL_LABELS: dict[int, tuple[str, str]] = {
    1: ("Revision 1", "the model as first built; the first gait library was made on it"),
    2: (
        "Revision 2",
        "Geyer & Herr's soft joint stops, a capped foot-placement target, the fibres' and the "
        "servos' work charged honestly",
    ),
    3: (
        "Revision 3",
        "revision 2 with the toes hinged on the ball, so a rising heel rolls the foot over it",
    ),
    4: (
        "Revision 4",
        "revision 3 with the toes' spring as the passive tissue it is: its recoil is no longer "
        "charged as servo work, nor its torque as servo torque",
    ),
    5: (
        "Revision 5",
        "revision 4 with the knee's own gains in the stance preparation (K_sp_knee, D_sp_knee), "
        "no longer the hip's",
    ),
    6: (
        "Revision 6",
        "revision 5 with the trunk's and thighs' lean, the head's pitch and the torso's tilt "
        "measured from gravity's vertical, not the ground's normal (the same on level ground)",
    ),
    7: (
        "Revision 7",
        "revision 6 with toes that stiffen under their load (the plantar fascia's windlass), so "
        "a running push-off no longer bends them onto their range",
    ),
    8: (
        "Revision 8",
        "revision 7 with the ankle's dorsiflexion stop at 30° instead of Geyer's 20°, so a "
        "running stance carries its load on the calf muscles, not on the stop",
    ),
}

#: The muscles (one leg) and the groups a strength factor may name; a factor applies to both
#: legs unless the name ends in _l or _r (SOL_l, plantarflexors_r). Factors multiply ("all" ×
#: a group × a muscle).
MUSCLE_NAMES = ("SOL", "TA", "GAS", "VAS", "HAM", "RF", "GLU", "HFL")
MUSCLE_LABELS = {
    "SOL": "soleus",
    "TA": "tibialis anterior",
    "GAS": "gastrocnemius",
    "VAS": "vasti",
    "HAM": "hamstrings",
    "RF": "rectus femoris",
    "GLU": "gluteus",
    "HFL": "hip flexors",
}
#: the suffixes that name one leg's muscle or group
SIDES = {"_l": "left", "_r": "right"}
MUSCLE_GROUPS: dict[str, tuple[str, ...]] = {
    "all": MUSCLE_NAMES,
    "plantarflexors": ("SOL", "GAS"),
    "dorsiflexors": ("TA",),
    "knee_extensors": ("VAS", "RF"),
    "knee_flexors": ("HAM", "GAS"),
    "hip_extensors": ("GLU", "HAM"),
    "hip_flexors": ("HFL", "RF"),
}
MIN_STRENGTH = 0.01  # F0 divides the feedback signals: a muscle cannot vanish
MAX_STRENGTH = 5.0
MAX_EXTRA_MASS_KG = 100.0
STATURE_RANGE_M = (1.0, 2.3)
MASS_RANGE_KG = (30.0, 200.0)

#: the body fields of a run or a simulation, with their ranges (strength is a mapping)
BODY_FIELDS: dict[str, tuple[float, float] | None] = {
    "strength": None,
    "stature": STATURE_RANGE_M,
    "mass": MASS_RANGE_KG,
    "extra_mass_torso": (0.0, MAX_EXTRA_MASS_KG),
    "extra_mass_legs": (0.0, MAX_EXTRA_MASS_KG),
}
#: the label and unit of each numeric body field, as a form shows it
BODY_LABELS: dict[str, tuple[str, str]] = {
    "stature": ("Stature", "m"),
    "mass": ("Body mass", "kg"),
    "extra_mass_torso": ("Extra mass on the torso", "kg"),
    "extra_mass_legs": ("Extra mass on each leg", "kg"),
}


def known_muscle(name: Any) -> bool:
    """A muscle or group a strength factor may name, optionally with _l or _r."""
    if not isinstance(name, str):
        return False
    base = name[:-2] if name[-2:] in SIDES else name
    return name in MUSCLE_GROUPS or base in (*MUSCLE_NAMES, *MUSCLE_GROUPS)


def check_number(field: str, value: Any, lo: float, hi: float) -> float:
    """A finite number within [lo, hi]; ValueError naming the field otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{field}: expected a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{field}: {value} is outside [{lo}, {hi}]")
    return float(value)


def check_body(body: Mapping[str, Any], prefix: str = "body.") -> dict[str, Any]:
    """A body change, checked: ``{"strength": {name: factor}, "stature": m, ...}`` with only the
    fields given. Raises ValueError naming the field (``body.strength.SOL: ...``)."""
    out: dict[str, Any] = {}
    for field, value in body.items():
        if field not in BODY_FIELDS:
            raise ValueError(
                f"{prefix}{field}: not a body field; choose from {', '.join(BODY_FIELDS)}"
            )
        if value is None:
            continue
        if field == "strength":
            if not isinstance(value, Mapping):
                raise ValueError(
                    f"{prefix}strength: expected a mapping of muscle or group to factor"
                )
            factors = {}
            for name, factor in value.items():
                if not known_muscle(name):
                    raise ValueError(
                        f"{prefix}strength.{name}: unknown muscle or group; choose a muscle "
                        f"({', '.join(MUSCLE_NAMES)}) or a group ({', '.join(MUSCLE_GROUPS)}), "
                        "either optionally with _l or _r"
                    )
                factors[name] = check_number(
                    f"{prefix}strength.{name}", factor, MIN_STRENGTH, MAX_STRENGTH
                )
            if factors:
                out["strength"] = factors
            continue
        lo, hi = BODY_FIELDS[field]  # type: ignore[misc]
        out[field] = check_number(f"{prefix}{field}", value, lo, hi)
    return out


__all__ = [
    "BODY_FIELDS",
    "BODY_LABELS",
    "DEFAULT_MODEL",
    "MASS_RANGE_KG",
    "MAX_EXTRA_MASS_KG",
    "MAX_STRENGTH",
    "MIN_STRENGTH",
    "MODELS",
    "MODEL_LABELS",
    "MUSCLE_GROUPS",
    "MUSCLE_LABELS",
    "MUSCLE_NAMES",
    "SIDES",
    "STATURE_RANGE_M",
    "check_body",
    "check_number",
    "known_muscle",
]
