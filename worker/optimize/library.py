"""The gait library: controller files in ``data/controllers/``.

A controller file is JSON::

    {"name": "walk-1.25",                            (default: the file name's stem)
     "values": {"<parameter>": <number>, ...},      every parameter of its space
     "metadata": {"preset": "walk-1.25",             a key of worker.sim.PRESETS
                  "config": {...},                   the SimConfig it was optimized under
                  "target_speed": 1.25, "duration": 10.0, "effort": "metabolic",
                  "planar": false, "seed": 1, "generations": 120, "popsize": 16,
                  "wall_time_s": 2400.0, "command": "gaitlab optimize ...",
                  "commit": "<git commit>", "cost": ..., ...}}

``metadata.config`` (else ``metadata.preset`` with the target speed, duration, effort and planar
flag applied) gives the simulation configuration; ``validate_controller`` checks the values
against that configuration's parameter space.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from worker.optimize.simconfig import as_sim_config, config_to_dict, replace_config

REPO_ROOT = Path(__file__).resolve().parents[2]
CONTROLLERS_DIR = REPO_ROOT / "data" / "controllers"

#: metadata keys that override the preset's configuration, and the SimConfig field they set
CONFIG_KEYS = ("target_speed", "duration", "effort", "planar", "objective", "w_effort", "model")


class ControllerError(ValueError):
    """A controller file that does not load or does not fit its parameter space."""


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
        """The simulation configuration's dict, as stored (no SimConfig built)."""
        stored = self.metadata.get("config")
        if isinstance(stored, Mapping):
            return dict(stored)
        from worker.sim import PRESETS

        preset = self.metadata.get("preset")
        if preset not in PRESETS:
            raise ControllerError(f"{self.name}: metadata.preset {preset!r} is not a preset")
        base = config_to_dict(PRESETS[preset].config)
        base.update({k: self.metadata[k] for k in CONFIG_KEYS if k in self.metadata})
        return base

    def config(self, *, duration: float | None = None, record: bool | None = None) -> Any:
        """The SimConfig to replay this controller with (optionally longer, recording)."""
        try:
            return replace_config(self.config_dict(), duration=duration, record=record)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(f"{self.name}: metadata.config: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "values": dict(self.values), "metadata": dict(self.metadata)}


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
    values = data["values"]
    if not isinstance(values, Mapping) or not values:
        raise ControllerError(f"{source}: 'values' must be a non-empty object")
    clean: dict[str, float] = {}
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ControllerError(f"{source}: values.{key} must be a number")
        if not math.isfinite(float(value)):
            raise ControllerError(f"{source}: values.{key} is not finite")
        clean[str(key)] = float(value)
    metadata = data["metadata"]
    if not isinstance(metadata, Mapping):
        raise ControllerError(f"{source}: 'metadata' must be an object")
    if "config" not in metadata and "preset" not in metadata:
        raise ControllerError(f"{source}: metadata needs 'preset' or 'config'")
    return Controller(name=name, values=clean, metadata=dict(metadata))


def controller_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A file path as given, or a library name (``walk-1.25``) in ``data/controllers/``."""
    path = Path(name_or_path)
    if path.suffix == ".json" or path.exists():
        return path
    return CONTROLLERS_DIR / f"{name_or_path}.json"


def load_controller(name_or_path: str | os.PathLike[str]) -> Controller:
    """Read a controller file (not validated against the parameter space: see validate)."""
    path = controller_path(name_or_path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ControllerError(f"{path}: no such controller file") from exc
    except (OSError, json.JSONDecodeError) as exc:
        raise ControllerError(f"{path}: not readable JSON ({exc})") from exc
    controller = parse_controller(data, source=str(path), default_name=path.stem)
    controller.path = path
    return controller


def validate_controller(controller: Controller) -> Any:
    """Check the values against the controller's parameter space; returns its SimConfig.

    Every parameter of the space must be given, no other, each within its bounds.
    """
    from worker.sim import param_space

    config = controller.config()
    space = param_space(config)
    names = list(space.names)
    unknown = sorted(set(controller.values) - set(names))
    if unknown:
        raise ControllerError(f"{controller.name}: {unknown[0]}: not a parameter of its space")
    missing = [n for n in names if n not in controller.values]
    if missing:
        raise ControllerError(f"{controller.name}: {missing[0]}: missing")
    try:
        space.validate(dict(controller.values))
    except Exception as exc:
        raise ControllerError(f"{controller.name}: {exc}") from exc
    return as_sim_config(config)


def list_controllers(directory: Path = CONTROLLERS_DIR) -> list[Path]:
    """The controller files of the library, sorted by name."""
    if not directory.is_dir():
        return []
    return sorted(directory.glob("*.json"))


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON so that a reader sees the old file or the new one, never half of one."""
    write_bytes_atomic(path, (json.dumps(data, indent=2, sort_keys=False) + "\n").encode())


def write_bytes_atomic(path: Path, payload: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
