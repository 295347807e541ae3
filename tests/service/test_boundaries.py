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


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _imports(path: str) -> set[str]:
    import ast

    tree = ast.parse((ROOT / path).read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


def test_the_cli_audiences_keep_to_their_layers() -> None:
    """The remote client talks HTTP only; the serving and admin commands never go through the
    API client; no command module imports another audience's, save the shared common.py (and
    the remote client reading the local admin's token file from serving)."""
    audiences = ("serving", "admin", "remote", "science")
    for name in audiences:
        imports = _imports(f"backend/cli/{name}.py")
        others = {f"backend.cli.{o}" for o in audiences if o != name}
        allowed = {"backend.cli.serving"} if name == "remote" else set()
        assert not (imports & others) - allowed, (name, imports & others)
    remote = _imports("backend/cli/remote.py")
    assert not {m for m in remote if m.startswith(("sqlalchemy", "backend.db", "backend.models"))}
    for name in ("serving", "admin"):
        assert "backend.client" not in _imports(f"backend/cli/{name}.py")
    code = (
        "import sys\n"
        "import backend.cli.remote\n"
        "bad = [m for m in sys.modules if m.startswith(('sqlalchemy', 'backend.db', 'backend.models', 'fastapi'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_handlers_build_no_queries() -> None:
    """HTTP handlers translate; queries live in repository.py, rules in service.py."""
    for path in ("backend/runs/endpoints.py",):
        imports = _imports(path)
        assert not {m for m in imports if m.startswith("sqlalchemy")}, (path, imports)
    for path in ("backend/runs/schemas.py", "backend/shares/schemas.py"):
        imports = _imports(path)
        assert not {m for m in imports if m.startswith(("sqlalchemy", "fastapi", "backend.db"))}


def test_the_dashboard_modules_keep_to_their_layers() -> None:
    """Pages compose panels; panels and the shared modules never import a page; no module
    puts a credential into a URL (the event stream sends it as a header)."""
    import re

    js = ROOT / "frontend" / "static" / "js"
    pattern = re.compile(r"""^\s*import\s[^'"]*['"]([^'"]+)['"]""", re.M)
    for path in js.rglob("*.js"):
        relative = path.relative_to(js).as_posix()
        if relative.startswith("vendor/"):
            continue
        source = path.read_text()
        targets = pattern.findall(source)
        if not relative.startswith("pages/") and relative != "app.js":
            assert not [t for t in targets if "pages/" in t], (relative, targets)
        assert "access_token" not in source and "EventSource(" not in source, relative


def test_the_kit_and_the_client_import_no_domain_above_them() -> None:
    for path in sorted((ROOT / "backend" / "kit").glob("*.py")):
        imports = _imports(f"backend/kit/{path.name}")
        assert not {m for m in imports if m.startswith(("backend.runs", "backend.shares"))}, path
    client = _imports("backend/client.py")
    assert not {m for m in client if m.startswith("backend.")}, client
