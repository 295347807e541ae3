"""The seams: the API imports no MuJoCo and no science; presets agree with worker.sim."""

from __future__ import annotations

import subprocess
import sys

import pytest

from backend.presets import PRESETS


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


def test_presets_match_the_simulation() -> None:
    sim = pytest.importorskip("worker.sim")
    assert list(PRESETS) == list(sim.PRESETS)
    for name, preset in PRESETS.items():
        config = sim.PRESETS[name].config
        assert (
            preset.gait,
            preset.target_speed,
            preset.duration,
            preset.effort,
            preset.planar,
        ) == (config.gait, config.target_speed, config.duration, config.effort, config.planar), name


def test_parameter_names_match_the_simulation() -> None:
    from backend.parameters import PARAMETER_NAMES, THREE_D_ONLY
    from worker.sim.params import DEFINITIONS

    assert list(PARAMETER_NAMES) == [d.name for d in DEFINITIONS]
    assert {d.name for d in DEFINITIONS if not d.planar} == THREE_D_ONLY
