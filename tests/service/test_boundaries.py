"""The seams: the API imports no MuJoCo and no science; the catalogue imports nothing but the
standard library, and everyone reads it rather than a copy of it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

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


# ---------------------------------------------------------------------- import cycles
PACKAGES = ("backend", "worker", "catalogue")
# worker.sim is the simulation kernel's own package with its own rules (it is pure: it imports
# nothing of backend or of the rest of worker, which test_layers_below_import_nothing_above checks)
OWN_RULES = ("worker.sim",)


def _modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def import_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports, at the top or inside a function alike (an
    import deferred into a function is still a dependency, and still a circle)."""
    modules = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*parent, base] if base else parent)
                names = [base, *(f"{base}.{alias.name}" for alias in node.names)]
            for name in names:
                target = resolve(name)
                if target is not None and target != module:
                    graph[module].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _own_rules(module: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in OWN_RULES)


def test_no_import_cycles_in_backend_worker_and_catalogue() -> None:
    graph = import_graph()
    graph = {
        m: {t for t in targets if not _own_rules(t)}
        for m, targets in graph.items()
        if not _own_rules(m)
    }
    assert cycles(graph) == []


def test_the_cycle_finder_finds_the_two_old_circles() -> None:
    """The check above can fail: put back either old circle and it is reported."""
    graph = {
        m: {t for t in targets if not _own_rules(t)}
        for m, targets in import_graph().items()
        if not _own_rules(m)
    }
    graph["backend.queue"].add("worker.celery_app")  # the queue built the workers' app
    graph["backend.db"].add("backend.events.store")  # db read the store's notify key
    found = cycles(graph)
    assert any({"backend.queue", "worker.celery_app", "worker.tasks"} <= set(c) for c in found)
    assert any({"backend.db", "backend.events.store", "backend.models"} <= set(c) for c in found)


def test_layers_below_import_nothing_above() -> None:
    graph = import_graph()
    # the database layer: sessions and engines know no tables, events or runs
    assert not {
        t
        for t in graph["backend.db"]
        if t.startswith(("backend.models", "backend.events.store", "backend.runs"))
    }
    assert graph["backend.models"] <= {"backend.db"}
    # sending tasks needs the Celery configuration and the names, never the tasks
    assert not {t for t in graph["backend.queue"] if t.startswith("worker")}
    assert not {t for t in graph["backend.broker"] if t.startswith("worker")}
    assert graph["backend.tasknames"] == set()
    # the run pipeline is the database side: no optimizer, no simulation, no Celery
    assert not {t for t in graph["backend.runs.pipeline"] if t.startswith("worker")}
    # the task glue: the registry, the steps and the stateless evaluation body, no logic
    assert graph["worker.tasks"] - {"backend", "worker"} <= {  # the packages' empty __init__
        "backend.tasknames",
        "worker.runner",
        "worker.optimize.evaluators",
    }
    # the optimizer and the simulation know nothing of the service
    for module, targets in graph.items():
        if module.startswith(("worker.optimize", "worker.sim")):
            assert not {t for t in targets if t.startswith("backend")}, module
            assert not {t for t in targets if t in ("worker.tasks", "worker.celery_app")}, module


def test_sending_a_task_imports_no_worker_code() -> None:
    code = (
        "import sys, tempfile\n"
        "from backend.queue import TaskQueue\n"
        "from backend.settings import Settings\n"
        "q = TaskQueue(Settings(_env_file=None, var_dir=tempfile.mkdtemp()))\n"
        "assert q.celery.conf.task_acks_late\n"
        "bad = [m for m in sys.modules if m.startswith('worker')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_every_task_is_registered_under_a_name_of_the_registry() -> None:
    pytest.importorskip("worker.optimize")
    from backend import tasknames
    from worker.celery_app import app
    from worker.optimize.evaluators import EVALUATE_BATCH_TASK

    app.loader.import_default_modules()
    ours = {name for name in app.tasks if name.startswith("gaitlab.")}
    assert ours == set(tasknames.ALL)
    assert EVALUATE_BATCH_TASK == tasknames.EVALUATE_BATCH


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
    for path in (
        "backend/runs/schemas.py",
        "backend/shares/schemas.py",
        "backend/auth/schemas.py",
    ):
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


def _writes_of_run_fields(source: str, fields: set[str]) -> list[int]:
    """Lines that assign an attribute named one of `fields` (`run.stage = …`; an object's own,
    `self.state = …`, is not a run's) or pass one as a keyword of a `.values(…)` call
    (`update(Run).values(stage=…)`)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, ast.AugAssign | ast.AnnAssign):
            targets = [node.target]
        lines += [
            t.lineno
            for t in targets
            if isinstance(t, ast.Attribute)
            and t.attr in fields
            and not (isinstance(t.value, ast.Name) and t.value.id == "self")
        ]
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "values"
        ):
            lines += [node.lineno for k in node.keywords if k.arg in fields]
    return lines


def test_only_the_state_machine_changes_a_runs_state_or_stage() -> None:
    """backend/runs/state.py is the one writer of a run's state and of its stage
    (docs/architecture.md): no other module of the backend or the worker assigns them."""
    fields = {"state", "stage", "stage_starts"}
    offenders = {}
    for path in sorted([*ROOT.glob("backend/**/*.py"), *ROOT.glob("worker/*.py")]):
        if path == ROOT / "backend/runs/state.py":
            continue
        lines = _writes_of_run_fields(path.read_text(), fields)
        if lines:
            offenders[str(path.relative_to(ROOT))] = lines
    assert offenders == {}, offenders
    # the check finds such writes where they are
    assert _writes_of_run_fields("run.stage = 2\nupdate(Run).values(stage_starts=[0])", fields) == [
        1,
        2,
    ]
