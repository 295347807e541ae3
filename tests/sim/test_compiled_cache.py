"""The compiled loop's on-disk cache follows every science module it compiles in.

Each test works on a copy of `worker/` in a temporary directory, so that its cache files and
its edit stay there: a rollout is run in a fresh process (compiling and caching the loop), one
module that `kernel.py` compiles in is edited, and a second fresh process must run the edited
code, not the machine code cached from before the edit.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

ROLLOUT = (
    "from worker.sim import SimConfig, param_space, simulate\n"
    "c = SimConfig(planar=True, duration=0.3)\n"
    "print(repr(simulate(param_space(c).initial, c).cost))\n"
)


def _cost(tree: Path) -> str:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHONPATH"))}
    env["PYTHONPATH"] = str(tree)
    out = subprocess.run(
        [sys.executable, "-c", ROLLOUT], cwd=tree, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


@pytest.fixture
def tree(tmp_path):
    dst = tmp_path / "worker"
    shutil.copytree(
        ROOT / "worker", dst, ignore=shutil.ignore_patterns("__pycache__", "optimize", "*.pyc")
    )
    (dst / "optimize").mkdir()
    (dst / "optimize" / "__init__.py").write_text("")
    # the parameter definitions the loop compiles in live in the catalogue
    shutil.copytree(
        ROOT / "catalogue", tmp_path / "catalogue", ignore=shutil.ignore_patterns("__pycache__")
    )
    return tmp_path


def test_the_digest_covers_the_parameter_definitions(tmp_path):
    """Their order is the index the loop reads each parameter at (PIdx): reordering them must
    recompile the loop, though no file of worker/sim changed."""
    from worker.sim.compiled import COMPILED_IN, SIM_DIR, sources_digest

    definitions = tmp_path / "parameters.py"
    definitions.write_bytes(COMPILED_IN[0].read_bytes())
    others = COMPILED_IN[1:]  # the world's constants
    before = sources_digest(SIM_DIR, (definitions, *others))
    assert before == sources_digest()  # the same contents as the catalogue's
    text = definitions.read_text()
    first, second = '    _p("p_SOL", 0.01, 0.01, 0.5),\n', '    _p("p_TA", 0.01, 0.01, 0.5),\n'
    assert first + second in text
    # the same name in another folder: the digest is cached by its arguments and hashes names
    (tmp_path / "reordered").mkdir()
    reordered = tmp_path / "reordered" / "parameters.py"
    reordered.write_text(text.replace(first + second, second + first))
    assert sources_digest(SIM_DIR, (reordered, *others)) != before


def test_the_digest_covers_the_world_constants(tmp_path):
    """The slope's transition length is compiled into the loop as a constant: an edit of the
    catalogue's world module must recompile it."""
    from worker.sim.compiled import COMPILED_IN, SIM_DIR, sources_digest

    world = next(p for p in COMPILED_IN if p.name == "world.py")
    copy = tmp_path / "world.py"
    text = world.read_text()
    assert "SLOPE_TRANSITION_M = 2.0\n" in text
    copy.write_text(text)
    rest = tuple(p for p in COMPILED_IN if p != world)
    before = sources_digest(SIM_DIR, (*rest, copy))
    (tmp_path / "edited").mkdir()
    edited = tmp_path / "edited" / "world.py"
    edited.write_text(text.replace("SLOPE_TRANSITION_M = 2.0\n", "SLOPE_TRANSITION_M = 3.0\n"))
    assert sources_digest(SIM_DIR, (*rest, edited)) != before


@pytest.mark.slow
def test_an_edit_of_a_compiled_in_module_reaches_the_rollout(tree):
    first = _cost(tree)
    assert _cost(tree) == first  # the cached loop gives the same result
    assert any((tree / "worker" / "sim" / "__pycache__").glob("kernel.run_steps-*.nbi"))
    seen = {first}
    # constants that only compiled functions read (kernel.py itself is never edited)
    for module, old, new in (
        ("muscles.py", "K_FV = 5.0", "K_FV = 4.0"),
        ("metabolics.py", "SHORTENING_COEFF = 0.25", "SHORTENING_COEFF = 0.5"),
    ):
        path = tree / "worker" / "sim" / module
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new))
        cost = _cost(tree)
        assert cost not in seen, f"{module}: the rollout still runs the code from before the edit"
        seen.add(cost)
