"""Controller files, the gait library's format, read in one place (plain JSON, no simulation).

A controller file is JSON::

    {"name": "walk-1.25",                            (default: the file name's stem)
     "values": {"<parameter>": <number>, ...},      every parameter of its space
     "metadata": {"preset": "walk-1.25",             a key of catalogue.PRESETS
                  "config": {...},                   the SimConfig it was optimized under
                  "target_speed": 1.25, "duration": 10.0, "effort": "metabolic",
                  "planar": false, "seed": 1, "generations": 120, "popsize": 16,
                  "wall_time_s": 2400.0, "command": "gaitlab optimize ...",
                  "commit": "<git commit>", "cost": ..., ...}}

``metadata.config`` (else ``metadata.preset`` with the target speed, duration, effort and planar
flag applied) gives the simulation configuration. The shipped library is ``data/controllers/``
(its intermediate stages, in ``stages/``, are not part of it). A *parameter set* is either a
controller file or a flat ``{name: number}`` object (``parameter_values``).

The API lists the library from these files (``backend/catalogue/library.py``); the worker checks
a controller against its parameter space and replays it (``worker/optimize/library.py``).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from catalogue.bodies import DEFAULT_MODEL, MODELS
from catalogue.parameters import of_revision
from catalogue.presets import PRESETS

REPO_ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS_DIR = REPO_ROOT / "data" / "controllers"
#: a controller's name as the API takes it (in paths and in warm_start.controller)
NAME_PATTERN = r"^[A-Za-z0-9._-]{1,100}$"
NAME = re.compile(NAME_PATTERN)
#: metadata keys that override the preset's configuration, and the SimConfig field they set
#: metadata keys that set the replay's configuration over the preset's (the body's for a what-if
#: study: a weaker muscle group, another stature or mass, a load)
CONFIG_KEYS = (
    "target_speed",
    "duration",
    "effort",
    "planar",
    "objective",
    "w_effort",
    "model",
    "strength",
    "stature",
    "mass",
    "extra_mass_torso",
    "extra_mass_legs",
    # the world it was optimized in (worker/optimize/world.py), replayed with it
    "pushes",
    "slope_deg",
    "sensor_noise",
    "motor_noise",
    "noise_seed",
    "terrain_roughness",
    "terrain_seed",
)


class ControllerError(ValueError):
    """A controller file that does not load or does not fit its parameter space."""


def is_plain_name(name: object) -> bool:
    """Whether ``name`` is a name the API serves: [A-Za-z0-9._-], 1 to 100 characters."""
    return isinstance(name, str) and NAME.match(name) is not None


@dataclass
class Controller:
    name: str
    values: dict[str, float]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def planar(self) -> bool:
        return bool(self.config_dict().get("planar", False))

    def config_dict(self) -> dict[str, Any]:
        """The simulation configuration's fields, as stored or from its preset."""
        stored = self.metadata.get("config")
        if isinstance(stored, Mapping):
            return dict(stored)
        preset = self.metadata.get("preset")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ControllerError(f"{self.name}: metadata.preset {preset!r} is not a preset")
        base = PRESETS[preset].sim_fields()
        base.update({k: self.metadata[k] for k in CONFIG_KEYS if k in self.metadata})
        return base

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "values": dict(self.values), "metadata": dict(self.metadata)}


def parse_values(values: Any, source: str) -> dict[str, float]:
    """``{name: float}`` from a decoded object of finite numbers (not booleans), not empty."""
    if not isinstance(values, Mapping) or not values:
        raise ControllerError(f"{source}: 'values' must be a non-empty object")
    clean: dict[str, float] = {}
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ControllerError(f"{source}: values.{key} must be a number")
        if not math.isfinite(float(value)):
            raise ControllerError(f"{source}: values.{key} is not finite")
        clean[str(key)] = float(value)
    return clean


def model_of(metadata: Mapping[str, Any]) -> int | None:
    """The model revision a parameter set's metadata says it was made on (its stored config's,
    else its own ``model``, else the default a preset replays on); None for one it cannot say
    (a value that is no revision: left to the configuration's check)."""
    config = metadata.get("config")
    source = config if isinstance(config, Mapping) else metadata
    model = source.get("model", DEFAULT_MODEL)
    if isinstance(model, bool) or not isinstance(model, int) or model not in MODELS:
        return None
    return model


def _own_revision(values: dict[str, float], metadata: Mapping[str, Any]) -> dict[str, float]:
    """``values`` without a value for a parameter of a revision after the set's own
    (`catalogue.parameters.of_revision`): such a value was never read by the gait."""
    model = model_of(metadata)
    return values if model is None else of_revision(values, model)


def parse_controller(
    data: Any, source: str = "controller", default_name: str | None = None
) -> Controller:
    """A Controller from the decoded JSON, checking its shape (not yet its parameter space).

    A file without a ``name`` is named by ``default_name`` (its file name's stem)."""
    if not isinstance(data, Mapping):
        raise ControllerError(f"{source}: expected a JSON object")
    for key in ("values", "metadata"):
        if key not in data:
            raise ControllerError(f"{source}: missing {key!r}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ControllerError(f"{source}: 'name' must be a non-empty string")
    values = parse_values(data["values"], source)
    metadata = data["metadata"]
    if not isinstance(metadata, Mapping):
        raise ControllerError(f"{source}: 'metadata' must be an object")
    if "config" not in metadata and "preset" not in metadata:
        raise ControllerError(f"{source}: metadata needs 'preset' or 'config'")
    return Controller(name=name, values=_own_revision(values, metadata), metadata=dict(metadata))


def parameter_values(data: Any, source: str) -> tuple[dict[str, float], dict[str, Any]]:
    """The values and the metadata of a decoded parameter set: a controller file
    (``{"values": {...}, "metadata": {...}}``, its metadata optional) or ``{name: number}``."""
    if not isinstance(data, Mapping):
        raise ControllerError(f"{source}: expected a JSON object of parameter values")
    if "values" in data:  # no parameter is called "values": this is a controller file
        given = data.get("metadata")
        metadata: dict[str, Any] = dict(given) if isinstance(given, Mapping) else {}
        values = parse_values(data["values"], source)
        return (_own_revision(values, metadata) if metadata else values), metadata
    return parse_values(data, source), {}


def read_json(path: Path) -> Any:
    """The decoded file; ControllerError naming the file when it is missing or not JSON."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ControllerError(f"{path}: no such controller file") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ControllerError(f"{path}: not readable JSON ({exc})") from exc


def controller_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A file path as given, or a library name (``walk-1.25``) in ``data/controllers/``."""
    path = Path(name_or_path)
    if path.suffix == ".json" or path.exists():
        return path
    return CONTROLLERS_DIR / f"{name_or_path}.json"


def load_controller(name_or_path: str | os.PathLike[str]) -> Controller:
    """Read a controller file (not checked against its parameter space)."""
    path = controller_path(name_or_path)
    controller = parse_controller(read_json(path), source=str(path), default_name=path.stem)
    controller.path = path
    return controller


def load_parameter_values(path: str | os.PathLike[str]) -> dict[str, float]:
    """The values of a parameter-set file (a controller file or ``{name: number}``)."""
    path = Path(path)
    return parameter_values(read_json(path), str(path))[0]


def list_controllers(directory: Path = CONTROLLERS_DIR) -> list[Path]:
    """The controller files of the library, sorted by name."""
    if not directory.is_dir():
        return []
    return sorted(directory.glob("*.json"))
