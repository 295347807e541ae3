"""The shipped gait library (`data/controllers/*.json`) as the API lists it.

The files are read by the catalogue's one reader of controller files
(`catalogue/controllers.py`, which describes the format). Each file is parsed once and read again
only when its modification time or size changes; files that do not parse, or whose name is not a
plain name the API can serve, are left out (and logged), so that one bad file does not take the
list down. The intermediate stages in `data/controllers/stages/` are not part of the library.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field, ValidationError

from catalogue import controllers as files
from catalogue.controllers import CONTROLLERS_DIR, NAME_PATTERN, ControllerError, is_plain_name

__all__ = ["CONTROLLERS_DIR", "LIBRARY", "NAME_PATTERN", "Controller", "Library", "LibraryError"]

log = logging.getLogger("gaitlab.library")
#: the headline metrics of a controller's metadata that the catalogue shows
METRICS: tuple[str, ...] = (
    "mean_speed",
    "speed_last_half",
    "stride_length_m",
    "stride_frequency_hz",
    "cost_of_transport",
    "distance_m",
    "duration_s",
    "fell",
)


class LibraryError(ControllerError):
    """A controller file that cannot be part of the library."""


class ControllerSummary(BaseModel):
    """A controller of the library, as `GET /api/controllers` lists it."""

    name: str = Field(description="the name to start a run from: warm_start.controller")
    label: str | None = None
    preset: str | None = Field(default=None, description="the preset it was optimized for")
    gait: str | None = None
    planar: bool | None = None
    target_speed: float | None = Field(default=None, description="m/s")
    effort: str | None = None
    objective: str | None = Field(default=None, description="the objective of its last stage")
    duration: float | None = Field(default=None, description="s of simulated time per rollout")
    generations: int | None = Field(default=None, description="generations of its whole chain")
    popsize: int | None = None
    total_wall_time_s: float | None = Field(
        default=None, description="wall time of the whole chain of commands that made it"
    )
    cost: float | None = None
    metrics: dict[str, float | bool | None] = Field(
        default_factory=dict,
        description="headline metrics of its check rollout: mean_speed (m/s), speed_last_half, "
        "stride_length_m, stride_frequency_hz, cost_of_transport (J/(kg·m)), distance_m, …",
    )


class ControllerList(BaseModel):
    items: list[ControllerSummary]


class ControllerDetail(ControllerSummary):
    values: dict[str, float] = Field(description="the controller's parameter values")


class Controller(files.Controller):
    """A controller of the library with the API's views of it."""

    def summary(self) -> ControllerSummary:
        return ControllerSummary.model_validate(self.summary_dict())

    def detail(self) -> ControllerDetail:
        return ControllerDetail.model_validate({**self.summary_dict(), "values": self.values})

    def summary_dict(self) -> dict[str, Any]:
        """The catalogue entry: what the controller is for, and how well it does it."""
        meta = self.metadata
        config: Mapping[str, Any] = meta.get("config") or {}
        if not isinstance(config, Mapping):
            config = {}

        def pick(key: str) -> Any:
            return meta.get(key, config.get(key))

        metrics: Mapping[str, Any] = meta.get("metrics") or {}
        if not isinstance(metrics, Mapping):
            metrics = {}
        return {
            "name": self.name,
            "label": meta.get("label") if isinstance(meta.get("label"), str) else None,
            "preset": pick("preset"),
            "gait": pick("gait"),
            "planar": pick("planar"),
            "target_speed": pick("target_speed"),
            "effort": pick("effort"),
            "objective": pick("objective"),
            "duration": pick("duration"),
            "generations": meta.get("generations"),
            "popsize": meta.get("popsize"),
            "total_wall_time_s": meta.get("total_wall_time_s", meta.get("wall_time_s")),
            "cost": meta.get("cost"),
            "metrics": {k: metrics[k] for k in METRICS if k in metrics},
        }


def parse(data: Any, default_name: str) -> Controller:
    """A Controller from a decoded controller file; ControllerError if it has not that shape."""
    parsed = files.parse_controller(data, source=default_name, default_name=default_name)
    if not is_plain_name(parsed.name):
        raise LibraryError(f"name {parsed.name!r} is not a plain name ([A-Za-z0-9._-])")
    controller = Controller(name=parsed.name, values=parsed.values, metadata=parsed.metadata)
    try:
        controller.summary()
    except ValidationError as exc:
        raise LibraryError(f"metadata: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}") from exc
    return controller


class Library:
    """The controller files of one directory, each re-read only when it changes on disk."""

    def __init__(self, directory: Path = CONTROLLERS_DIR):
        self.directory = directory
        self._files: dict[Path, tuple[tuple[int, int], Controller | None]] = {}
        self._lock = threading.Lock()

    def _load(self, path: Path) -> Controller | None:
        try:
            stat = path.stat()
        except OSError:
            return None
        stamp = (stat.st_mtime_ns, stat.st_size)
        with self._lock:
            cached = self._files.get(path)
        if cached is not None and cached[0] == stamp:
            return cached[1]
        try:
            controller: Controller | None = parse(files.read_json(path), path.stem)
        except ControllerError as exc:
            log.warning("controller file %s left out of the library: %s", path.name, exc)
            controller = None
        with self._lock:
            self._files[path] = (stamp, controller)
        return controller

    def controllers(self) -> dict[str, Controller]:
        """Every controller by name, sorted by name (the first file wins a name given twice)."""
        paths = sorted(self.directory.glob("*.json")) if self.directory.is_dir() else []
        with self._lock:  # forget the files that are gone
            for gone in set(self._files) - set(paths):
                del self._files[gone]
        out: dict[str, Controller] = {}
        for path in paths:
            controller = self._load(path)
            if controller is not None and controller.name not in out:
                out[controller.name] = controller
        return dict(sorted(out.items()))

    def get(self, name: str) -> Controller | None:
        """The controller of that name; None for an unknown or malformed name. The name is
        looked up among the loaded files, never turned into a path."""
        if not is_plain_name(name):
            return None
        return self.controllers().get(name)


LIBRARY = Library()
