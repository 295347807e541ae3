"""A recorded gait as OpenSim files: its joint angles as a motion (.mot) and its muscle
activations as states (.sto), both in OpenSim's Storage format, so that a gait opens in OpenSim
or SCONE. The standard library only: the API and the command line write the same text.

A Storage file is a header (`name`, `version=1`, `nRows`, `nColumns`, `inDegrees`, `endheader`)
and a tab-separated table whose first column is `time`. The motion's columns are the
coordinates of OpenSim's gait models (gait2392, gait2354 and Rajagopal 2016's, with the arms of
Hamner et al. 2010), each from the recording's joint angle of the same motion, in degrees:

- `pelvis_tilt`, `pelvis_list`, `pelvis_rotation`: the recording's, + posterior tilt, + the
  left side up (a rotation about the forward axis), + a turn to the left; OpenSim's rotations
  about its z (right), x (forward) and y (up) axes have the same signs.
- `pelvis_tx`, `pelvis_ty`, `pelvis_tz` (m): the pelvis body's origin in OpenSim's ground frame
  (x forward, y up, z to the right), i.e. MuJoCo's (x, z, −y).
- `hip_flexion`, `hip_adduction`, `hip_rotation` (+ flexion, adduction, internal rotation),
  `ankle_angle` (+ dorsiflexion), `subtalar_angle` (+ inversion), `mtp_angle` (+ toe
  extension): the same signs in both models, each side.
- `knee_angle` = −knee flexion: gait2392's and gait2354's knee_angle runs from −120° to 10°,
  negative in flexion (Rajagopal 2016's knee_angle is positive in flexion: negate the column for
  that model).
- `lumbar_extension` = −back flexion, `lumbar_bending` (+ to the right), `lumbar_rotation` (+ to
  the left); `arm_flex` (+ flexion), `arm_add` = −shoulder abduction, `arm_rot` (+ internal),
  `elbow_flex`. The neck and the forearm's pronation have no coordinate in those models and are
  left out. A planar gait has only the sagittal coordinates.

The states' columns follow OpenSim 4's state names, `/forceset/<muscle>/activation`, one per
muscle of the recording (`SOL_r`, `GAS_l`, …: the model's own names, which an OpenSim model's
muscles differ from; SCONE and OpenSim map them by name).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

FORMATS = ("mot", "sto")
SIDES = ("r", "l")


class ExportError(ValueError):
    """A recording that holds nothing to export (no trajectories, or not the columns asked for)."""


def _same(name: str) -> Callable[[Mapping[str, Sequence[float]]], Sequence[float] | None]:
    return lambda joints: joints.get(name)


def _negated(name: str) -> Callable[[Mapping[str, Sequence[float]]], Sequence[float] | None]:
    def read(joints: Mapping[str, Sequence[float]]) -> Sequence[float] | None:
        values = joints.get(name)
        return None if values is None else [-v for v in values]

    return read


def _coordinates() -> list[tuple[str, Callable[[Mapping[str, Sequence[float]]], Any]]]:
    """(OpenSim coordinate, reader of the recording's joint angles), in OpenSim's order."""
    out: list[tuple[str, Callable[[Mapping[str, Sequence[float]]], Any]]] = [
        ("pelvis_tilt", _same("pelvis_tilt")),
        ("pelvis_list", _same("pelvis_list")),
        ("pelvis_rotation", _same("pelvis_rotation")),
    ]
    for s in SIDES:
        out += [
            (f"hip_flexion_{s}", _same(f"hip_flexion_{s}")),
            (f"hip_adduction_{s}", _same(f"hip_adduction_{s}")),
            (f"hip_rotation_{s}", _same(f"hip_rotation_{s}")),
            (f"knee_angle_{s}", _negated(f"knee_flexion_{s}")),
            (f"ankle_angle_{s}", _same(f"ankle_dorsiflexion_{s}")),
            (f"subtalar_angle_{s}", _same(f"ankle_inversion_{s}")),
            (f"mtp_angle_{s}", _same(f"toe_extension_{s}")),
        ]
    out += [
        ("lumbar_extension", _negated("back_flexion")),
        ("lumbar_bending", _same("back_bending")),
        ("lumbar_rotation", _same("back_rotation")),
    ]
    for s in SIDES:
        out += [
            (f"arm_flex_{s}", _same(f"shoulder_flexion_{s}")),
            (f"arm_add_{s}", _negated(f"shoulder_abduction_{s}")),
            (f"arm_rot_{s}", _same(f"shoulder_rotation_{s}")),
            (f"elbow_flex_{s}", _same(f"elbow_flexion_{s}")),
        ]
    return out


COORDINATES = _coordinates()
#: the columns that are translations (m), written after the pelvis's rotations
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")


def _trajectories(document: Mapping[str, Any]) -> Mapping[str, Any]:
    trajectories = document.get("trajectories")
    if not isinstance(trajectories, Mapping) or not trajectories.get("time"):
        raise ExportError("the recording holds no trajectories")
    return trajectories


def _pelvis_translation(trajectories: Mapping[str, Any]) -> list[list[float]] | None:
    bodies = trajectories.get("bodies")
    if not isinstance(bodies, Mapping):
        return None
    names = bodies.get("names") or []
    pos = bodies.get("pos") or []
    if "pelvis" not in names or not pos:
        return None
    i = names.index("pelvis")
    # MuJoCo: z up, x forward, y to the left; OpenSim's ground: y up, x forward, z to the right
    xs = [frame[i][0] for frame in pos]
    ys = [frame[i][2] for frame in pos]
    zs = [-frame[i][1] for frame in pos]
    return [xs, ys, zs]


def motion_columns(document: Mapping[str, Any]) -> dict[str, list[float]]:
    """The motion's columns by name, `time` first: the coordinates the recording has."""
    trajectories = _trajectories(document)
    joints = trajectories.get("joint_angles_deg")
    if not isinstance(joints, Mapping) or not joints:
        raise ExportError("the recording holds no joint angles")
    columns: dict[str, list[float]] = {"time": list(trajectories["time"])}
    for name, read in COORDINATES[:3]:
        values = read(joints)
        if values is not None:
            columns[name] = list(values)
    translation = _pelvis_translation(trajectories)
    if translation is not None:
        columns.update(zip(TRANSLATIONS, translation, strict=True))
    for name, read in COORDINATES[3:]:
        values = read(joints)
        if values is not None:
            columns[name] = list(values)
    return columns


def activation_columns(document: Mapping[str, Any]) -> dict[str, list[float]]:
    """The states' columns by name, `time` first: every muscle's activation."""
    trajectories = _trajectories(document)
    muscles = trajectories.get("muscles")
    activation = muscles.get("activation") if isinstance(muscles, Mapping) else None
    if not isinstance(activation, Mapping) or not activation:
        raise ExportError("the recording holds no muscle activations")
    names = list(muscles.get("names") or activation)  # type: ignore[union-attr]
    columns: dict[str, list[float]] = {"time": list(trajectories["time"])}
    for name in names:
        if name in activation:
            columns[f"/forceset/{name}/activation"] = list(activation[name])
    return columns


def _number(value: float) -> str:
    if not math.isfinite(value):
        raise ExportError(f"a value is not finite: {value!r}")
    return repr(float(value))


def storage(name: str, columns: Mapping[str, Sequence[float]], *, in_degrees: bool) -> str:
    """A table as an OpenSim Storage file (version 1): the header, then one row per sample."""
    rows = len(columns["time"])
    for column, values in columns.items():
        if len(values) != rows:
            raise ExportError(f"{column}: {len(values)} values, {rows} times")
    lines = [
        name,
        "version=1",
        f"nRows={rows}",
        f"nColumns={len(columns)}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        "endheader",
        "\t".join(columns),
    ]
    table = list(columns.values())
    for i in range(rows):
        lines.append("\t".join(_number(values[i]) for values in table))
    return "\n".join(lines) + "\n"


def export(document: Mapping[str, Any], fmt: str, name: str = "gaitlab") -> str:
    """The recording as a .mot (joint angles, degrees) or a .sto (activations)."""
    if fmt == "mot":
        return storage(name, motion_columns(document), in_degrees=True)
    if fmt == "sto":
        return storage(name, activation_columns(document), in_degrees=False)
    raise ExportError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")


def read_storage(text: str) -> tuple[dict[str, str], dict[str, list[float]]]:
    """A Storage file's header fields and its columns by name (what `storage` writes)."""
    head, _, body = text.partition("endheader\n")
    lines = head.splitlines()
    header = {"name": lines[0] if lines else ""}
    for line in lines[1:]:
        key, sep, value = line.partition("=")
        if sep:
            header[key.strip()] = value.strip()
    rows = [line.split("\t") for line in body.splitlines() if line.strip()]
    if not rows:
        return header, {}
    names = rows[0]
    columns: dict[str, list[float]] = {n: [] for n in names}
    for row in rows[1:]:
        if len(row) != len(names):
            raise ExportError(f"a row has {len(row)} values, the header {len(names)} columns")
        for n, v in zip(names, row, strict=True):
            columns[n].append(float(v))
    return header, columns
