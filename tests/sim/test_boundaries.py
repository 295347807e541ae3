"""The rules of docs/architecture.md for worker/sim, checked.

- worker.sim is pure: it imports nothing of the service (backend), the optimizer
  (worker.optimize), Celery or the database layer.
- The science modules (muscles, metabolics, reflexes, servos, stops, objective, layout) know
  nothing of MuJoCo: only the body (body.py), the loop (kernel.py), the rollout and the CLI
  touch it, so each law can be read and tested on plain numbers.
- Every compiled function of worker/sim is cached under the science digest (compiled.py).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SIM = Path(__file__).resolve().parents[2] / "worker" / "sim"
SCIENCE = ("muscles", "metabolics", "reflexes", "servos", "stops", "objective", "layout")


def test_the_simulation_imports_nothing_of_the_service():
    code = (
        "import sys\n"
        "import worker.sim, worker.sim.cli\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('backend', 'celery', 'sqlalchemy',"
        " 'fastapi', 'redis', 'cma') or m.startswith('worker.optimize')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("module", SCIENCE)
def test_the_science_modules_know_nothing_of_mujoco(module):
    assert "mujoco" not in _imports(SIM / f"{module}.py")


def test_every_compiled_function_is_stamped_with_the_science_digest():
    code = (
        "import worker.sim.kernel as k, worker.sim.reflexes as r, worker.sim.objective as o\n"
        "from worker.sim.compiled import sources_digest\n"
        "for f in (k.run_steps, r.stimulate, o.head_term):\n"
        "    assert f._cache._impl.locator.get_source_stamp() == sources_digest(), f\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
