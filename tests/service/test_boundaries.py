"""The seams: the API imports no MuJoCo and no science; the catalogue imports nothing but the
standard library, and everyone reads it rather than a copy of it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running `code`."""
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys\nprint('\\n'.join(sorted(sys.modules)))"],
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    return set(out.stdout.split())


def test_the_api_imports_no_science() -> None:
    code = (
        "import sys\n"
        "from backend.app import create_app\n"
        "from backend.settings import Settings\n"
        "import tempfile\n"
        "create_app(Settings(_env_file=None, var_dir=tempfile.mkdtemp()))\n"
        "import backend.cli, backend.client, worker.celery_app\n"
        "bad = [m for m in sys.modules if m.startswith(('mujoco', 'numba', 'worker.sim', 'worker.optimize', 'cma'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_importing_the_catalogue_loads_no_mujoco_numba_or_numpy() -> None:
    loaded = _modules_after(
        "import catalogue, catalogue.choices, catalogue.controllers, catalogue.parameters, "
        "catalogue.presets, catalogue.runs\n"
        "catalogue.load_controller('walk-1.25')"
    )
    assert "catalogue.controllers" in loaded  # the probe did run
    heavy = sorted(
        m
        for m in loaded
        if m.split(".")[0] in {"mujoco", "numba", "numpy", "backend", "worker", "pydantic"}
    )
    assert heavy == []


def test_the_catalogue_imports_the_standard_library_only() -> None:
    """Read from the source, so that an import behind a condition or in a function counts too."""
    allowed = set(sys.stdlib_module_names) | {"catalogue"}
    for path in sorted((ROOT / "catalogue").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name} imports {name}"


def test_the_catalogue_is_kept_once() -> None:
    """The names and definitions it holds are not written out again anywhere else: the worker's
    and the API's are the catalogue's own objects."""
    import catalogue
    from backend.catalogue.library import CONTROLLERS_DIR
    from backend.runs import state
    from worker import sim
    from worker.optimize import cli
    from worker.sim import params

    assert sim.EFFORTS is catalogue.EFFORTS and cli.EFFORTS is catalogue.EFFORTS
    assert sim.OBJECTIVES is catalogue.OBJECTIVES and sim.GAITS is catalogue.GAITS
    assert params.DEFINITIONS is catalogue.DEFINITIONS
    assert state.RunState is catalogue.RunState and state.TERMINAL is catalogue.TERMINAL_STATES
    assert CONTROLLERS_DIR is catalogue.CONTROLLERS_DIR
    assert list(sim.PRESETS) == list(catalogue.PRESETS)
    for name, preset in catalogue.PRESETS.items():
        assert {k: getattr(sim.PRESETS[name].config, k) for k in preset.sim_fields()} == (
            preset.sim_fields()
        )
    for gone in ("presets.py", "parameters.py", "library.py", "meta.py"):
        assert not (ROOT / "backend" / gone).exists(), gone
