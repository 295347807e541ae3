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
