"""The real gaitlab stack for the browser tests and the screenshots: the API under uvicorn and a
Celery worker, both as subprocesses on the embedded default (SQLite, filesystem broker) in a
temporary folder, with a known admin token and a second, non-admin user."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from backend.cli import worker_command

ROOT = Path(__file__).resolve().parents[2]
ADMIN_TOKEN = "gla_browser-tests-admin-token-0123456789abcdef"
OTHER_TOKEN = "gla_browser-tests-other-user-token-0123456789"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class LiveApp:
    url: str
    var_dir: Path
    admin_token: str = ADMIN_TOKEN
    other_token: str = OTHER_TOKEN
    processes: list[subprocess.Popen] = field(default_factory=list)

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token or self.admin_token}"}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30)

    def logs(self) -> str:
        """The API's and the worker's errors (and the watchdog's lines), then the logs' ends."""
        out = []
        for name in ("api.log", "worker.log"):
            path = self.var_dir / name
            if not path.exists():
                continue
            text = path.read_text(errors="replace")
            marks = [
                line
                for line in text.splitlines()
                if any(k in line for k in ("ERROR", "CRITICAL", "watchdog", "Error:"))
            ]
            out.append(f"--- {name}: errors ---\n" + "\n".join(marks[-30:]))
            out.append(f"--- {name}: end ---\n{text[-2500:]}")
        return "\n".join(out)


def _env(var_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        GAITLAB_VAR_DIR=str(var_dir),
        GAITLAB_ADMIN_TOKEN=ADMIN_TOKEN,
        PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""),
        PYTHONUNBUFFERED="1",
        # a lab that shares its runs: the second user opens the admin's run read-only
        GAITLAB_RUN_VISIBILITY="lab",
        # the webhook tests' receiver listens on loopback, and a failed attempt is retried soon
        GAITLAB_WEBHOOKS_ALLOW_PRIVATE="true",
        GAITLAB_WEBHOOK_RETRY_BASE_S="1",
    )
    env.pop("GAITLAB_DATABASE_URL", None)
    env.pop("GAITLAB_BROKER_URL", None)
    env.pop("GAITLAB_REDIS_URL", None)
    # The embedded default (filesystem broker) unless a broker is named for these tests, e.g.
    # GAITLAB_BROWSER_BROKER_URL=redis://127.0.0.1:6379/13 (a database of its own).
    broker = os.environ.get("GAITLAB_BROWSER_BROKER_URL")
    if broker:
        env["GAITLAB_BROKER_URL"] = broker
    return env


def _prepare_database(env: dict[str, str]) -> None:
    """Migrate the empty database and create the admin and a second user with known tokens."""
    code = f"""
from backend.settings import Settings
from backend.db import Database, upgrade
from backend.auth.service import create_user, ensure_admin, issue_token
settings = Settings()
upgrade(settings.database_url)
db = Database(settings.database_url)
with db.write() as session:
    ensure_admin(session, token={ADMIN_TOKEN!r})
    ana = create_user(session, "ana")
    issue_token(session, ana, "browser tests", token={OTHER_TOKEN!r})
db.dispose()
"""
    subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, check=True, timeout=120)


@contextlib.contextmanager
def live_app(*, worker: bool = True) -> Iterator[LiveApp]:
    var_dir = Path(tempfile.mkdtemp(prefix="gaitlab-browser-"))
    env = _env(var_dir)
    port = free_port()
    app = LiveApp(url=f"http://127.0.0.1:{port}", var_dir=var_dir)
    logs = contextlib.ExitStack()
    try:
        _prepare_database(env)
        nice = ["nice", "-n", "10"] if shutil.which("nice") else []
        api_log = logs.enter_context(open(var_dir / "api.log", "wb"))  # noqa: SIM115 (closed by logs)
        app.processes.append(
            subprocess.Popen(
                [
                    *nice,
                    sys.executable,
                    "-m",
                    "uvicorn",
                    "backend.app:create_app",
                    "--factory",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                    "--log-level",
                    "warning",
                ],
                env=env,
                cwd=ROOT,
                stdout=api_log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        )
        if worker and (ROOT / "worker" / "tasks.py").exists():
            worker_log = logs.enter_context(open(var_dir / "worker.log", "wb"))  # noqa: SIM115
            app.processes.append(
                subprocess.Popen(
                    [
                        *nice,
                        *worker_command(
                            None,
                            2,
                            name=f"browser-tests-{port}@%h",
                            queue="gaitlab",
                            loglevel="WARNING",
                        ),
                    ],
                    env=env,
                    cwd=ROOT,
                    stdout=worker_log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
            )
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{app.url}/api/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if any(p.poll() is not None for p in app.processes):
                raise RuntimeError(f"the gaitlab stack did not start\n{app.logs()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the API did not answer /api/health\n{app.logs()}")
            time.sleep(0.2)
        yield app
    finally:
        for p in app.processes:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGTERM)
        for p in app.processes:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
        logs.close()
        shutil.rmtree(var_dir, ignore_errors=True)


if __name__ == "__main__":
    # Development aid: start the stack and print a dashboard URL until interrupted.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # clean up the stack on SIGTERM too
    with live_app(worker="--no-worker" not in sys.argv) as running:
        print(f"{running.url}/?token={running.admin_token}", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            while True:
                time.sleep(1)
