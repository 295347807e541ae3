"""The catalogue: what a run can be, as plain data that the API, the worker, the command lines and
the dashboard (through `GET /api/catalogue`) all read.

- `choices`: the gaits (with the target speeds each takes), effort models and objectives, each
  with its label and one-line description;
- `presets`: the presets (a gait at a speed, planar or 3D);
- `parameters`: the controller's parameter definitions (names, bounds, initial values, the free
  set, the 3D-only ones);
- `runs`: a run's numeric options with their ranges and defaults, and the run states;
- `controllers`: the one reader of controller files (the gait library's format);
- `stages`: what a stage of a run sets, the rules that end one early, a stored run as stages;
- `templates`: named staged runs, the curricula that made the library;
- `world`: the world a run is optimized in (pushes, slope, uneven ground, noise), its ranges and
  its one check.

It imports the standard library only: no MuJoCo, numba or numpy, nothing of `backend` or `worker`
(`tests/service/test_boundaries.py`).
"""

from catalogue.choices import (
    DEFAULT_EFFORT,
    DEFAULT_OBJECTIVE,
    EFFORT_CHOICES,
    EFFORTS,
    GAIT_CHOICES,
    GAITS,
    OBJECTIVE_CHOICES,
    OBJECTIVES,
    Choice,
    Gait,
    gait,
)
from catalogue.controllers import (
    CONTROLLERS_DIR,
    NAME_PATTERN,
    Controller,
    ControllerError,
    list_controllers,
    load_controller,
    parse_controller,
)
from catalogue.parameters import (
    DEFINITIONS,
    INHERITS,
    PARAMETER_NAMES,
    SINCE,
    THREE_D_ONLY,
    ParamDef,
)
from catalogue.presets import DEFAULT_PRESET, PRESETS, Preset
from catalogue.runs import (
    RUN_DEFAULTS,
    RUN_OPTIONS,
    RUN_STATES,
    TERMINAL_STATES,
    RunOption,
    RunState,
    is_terminal,
)
from catalogue.stages import (
    LAST_STAGE_FIELDS,
    MAX_STAGES,
    RUN_STAGE_FIELDS,
    STAGE_FIELDS,
    STOP_RULE_NAMES,
    STOP_RULES,
    is_default_name,
    planar_after_3d,
    run_stages,
    stage_name,
)
from catalogue.templates import TEMPLATE_NAMES, TEMPLATES, Template

__all__ = [
    "CONTROLLERS_DIR",
    "DEFAULT_EFFORT",
    "DEFAULT_OBJECTIVE",
    "DEFAULT_PRESET",
    "DEFINITIONS",
    "EFFORTS",
    "MAX_STAGES",
    "EFFORT_CHOICES",
    "GAITS",
    "GAIT_CHOICES",
    "INHERITS",
    "NAME_PATTERN",
    "OBJECTIVES",
    "OBJECTIVE_CHOICES",
    "PARAMETER_NAMES",
    "PRESETS",
    "RUN_DEFAULTS",
    "RUN_OPTIONS",
    "LAST_STAGE_FIELDS",
    "RUN_STAGE_FIELDS",
    "RUN_STATES",
    "SINCE",
    "STAGE_FIELDS",
    "STOP_RULES",
    "STOP_RULE_NAMES",
    "TEMPLATES",
    "TEMPLATE_NAMES",
    "TERMINAL_STATES",
    "THREE_D_ONLY",
    "Choice",
    "Controller",
    "ControllerError",
    "Gait",
    "ParamDef",
    "Preset",
    "RunOption",
    "RunState",
    "Template",
    "gait",
    "is_default_name",
    "is_terminal",
    "list_controllers",
    "load_controller",
    "parse_controller",
    "planar_after_3d",
    "run_stages",
    "stage_name",
]
