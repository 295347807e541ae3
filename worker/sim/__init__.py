"""The simulation: a muscle-driven humanoid under a reflex controller, and its objective.

Pure: a parameter set and a configuration go in, a result comes out (no database, no files,
no global state beyond per-process caches of the compiled model).
"""

# ruff: noqa: E402  (the cache locators must be configured before the compiled modules load)
from . import compiled

compiled.configure()  # before any compiled module is imported: see compiled.py

from .body import build_model, build_spec, export_mjcf
from .config import (
    EFFORTS,
    GAITS,
    MODELS,
    OBJECTIVES,
    PRESETS,
    ConfigError,
    Preset,
    SimConfig,
    preset,
)
from .params import ParamError, ParamSpace, load_params, param_space, save_params
from .result import Result
from .rollout import simulate

__all__ = [
    "EFFORTS",
    "GAITS",
    "MODELS",
    "OBJECTIVES",
    "PRESETS",
    "ConfigError",
    "ParamError",
    "ParamSpace",
    "Preset",
    "Result",
    "SimConfig",
    "build_model",
    "build_spec",
    "export_mjcf",
    "load_params",
    "param_space",
    "preset",
    "save_params",
    "simulate",
]
