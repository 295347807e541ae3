"""The science commands, dispatched to worker.sim / worker.optimize's own command lines (their
--help says the rest). Imported lazily: the service's commands load no MuJoCo."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from backend.cli.common import fail

SCIENCE = {
    "simulate": ("worker.sim.cli", "simulate_main", "run one rollout of the simulation"),
    "model": ("worker.sim.cli", "model_main", "write the compiled model (MJCF)"),
    "optimize": ("worker.optimize.cli", "optimize_main", "optimize a gait locally (CMA-ES)"),
    "report": ("worker.optimize.cli", "report_main", "report on a local optimization"),
}


#: `gaitlab export FILE.json`: a controller file replayed and written for OpenSim (a run id is the
#: remote command's)
CONTROLLER_EXPORT = ("worker.optimize.cli", "export_main")


def is_controller_export(argv: Sequence[str]) -> bool:
    """Whether `gaitlab export …` names a controller file rather than a run."""
    return len(argv) > 1 and argv[0] == "export" and argv[1].endswith(".json")


def dispatch_export(argv: Sequence[str]) -> int:
    module_name, function = CONTROLLER_EXPORT
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        return fail(f"export of a controller file is not available: {exc}", 1)
    return int(getattr(module, function)(list(argv)) or 0)


def dispatch(name: str, argv: Sequence[str]) -> int:
    module_name, function, _ = SCIENCE[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        return fail(f"{name} is not available: {exc}", 1)
    return int(getattr(module, function)(list(argv)) or 0)


def register(sub: Any) -> None:
    for name, (_module, _function, text) in SCIENCE.items():
        sub.add_parser(name, help=text, add_help=False)
