"""The gait library on the worker's side: a controller's SimConfig, and its check against its
parameter space.

Controller files are read by the catalogue (``catalogue/controllers.py``, which describes the
format); this module adds what needs the simulation: ``Controller.config`` builds the SimConfig
to replay it with, ``validate_controller`` checks the values against that configuration's
parameter space.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from catalogue import controllers as files
from catalogue.controllers import (
    CONTROLLERS_DIR,
    REPO_ROOT,
    ControllerError,
    controller_path,
    list_controllers,
)
from worker.optimize.simconfig import as_sim_config, replace_config

__all__ = [
    "CONTROLLERS_DIR",
    "REPO_ROOT",
    "Controller",
    "ControllerError",
    "controller_path",
    "list_controllers",
    "load_controller",
    "validate_controller",
    "write_bytes_atomic",
    "write_json_atomic",
]


class Controller(files.Controller):
    """A controller of the library, with the SimConfig it replays under."""

    def config(self, *, duration: float | None = None, record: bool | None = None) -> Any:
        """The SimConfig to replay this controller with (optionally longer, recording)."""
        try:
            return replace_config(self.config_dict(), duration=duration, record=record)
        except ControllerError:
            raise
        except Exception as exc:
            raise ControllerError(f"{self.name}: metadata.config: {exc}") from exc


def load_controller(name_or_path: str | os.PathLike[str]) -> Controller:
    """Read a controller file (not validated against the parameter space: see validate)."""
    c = files.load_controller(name_or_path)
    return Controller(name=c.name, values=c.values, metadata=c.metadata, path=c.path)


def validate_controller(controller: Controller) -> Any:
    """Check the values against the controller's parameter space; returns its SimConfig.

    Every parameter of the space must be given, no other, each within its bounds; a controller
    of an earlier model revision than a parameter's (`catalogue.parameters.SINCE`) may lack it.
    """
    from catalogue.parameters import SINCE
    from worker.sim import param_space

    config = controller.config()
    space = param_space(config)
    names = list(space.names)
    unknown = sorted(set(controller.values) - set(names))
    if unknown:
        raise ControllerError(f"{controller.name}: {unknown[0]}: not a parameter of its space")
    missing = [n for n in names if n not in controller.values and SINCE.get(n, 1) <= space.model]
    if missing:
        raise ControllerError(f"{controller.name}: {missing[0]}: missing")
    try:
        space.validate(dict(controller.values))
    except Exception as exc:
        raise ControllerError(f"{controller.name}: {exc}") from exc
    return as_sim_config(config)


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
