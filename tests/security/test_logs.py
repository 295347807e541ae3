"""No secret in any log line: the API served by uvicorn (as `gaitlab api` serves it) and a
Celery worker, through a run's whole life, with every way a credential travels (header,
`?access_token=` for event streams, the dashboard's `/?token=`, share links in paths) and a
database URL with a password; their logs must not hold any of them."""

from __future__ import annotations

import os
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from backend.auth import service as auth
from backend.cli import worker_command
from backend.db import Database, upgrade
from backend.settings import Settings
from tests.service.conftest import create_pg_database, drop_pg_database, postgres_available

pytest.importorskip("worker.optimize")
ROOT = Path(__file__).resolve().parents[2]
RUN = {"preset": "planar-walk-1.25", "popsize": 4, "generations": 2, "duration": 0.3, "seed": 1}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(predicate, what: str, timeout_s: float = 240.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            value = predicate()
        except httpx.HTTPError:
            value = None
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def test_no_secret_reaches_a_log_line(tmp_path: Path, kind: str) -> None:
    password = "pw-" + secrets.token_hex(8)
    name = None
    if kind == "sqlite":
        url = f"sqlite:///{tmp_path / 'gaitlab.sqlite'}"
    else:
        if not postgres_available():
            pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
        name = create_pg_database()  # the server trusts 127.0.0.1: the password is only carried
        url = f"postgresql+psycopg://postgres:{password}@127.0.0.1:5432/{name}"
    admin_token = "operator-chosen-" + secrets.token_hex(12)  # no gla_ prefix
    port = free_port()
    env = {
        **os.environ,
        "GAITLAB_VAR_DIR": str(tmp_path / "var"),
        "GAITLAB_DATABASE_URL": url,
        "GAITLAB_BROKER_URL": "filesystem://",
        "GAITLAB_QUEUE": f"logs-{secrets.token_hex(4)}",
        "GAITLAB_ADMIN_TOKEN": admin_token,
        "GAITLAB_BROKER_POLLING_INTERVAL_S": "0.05",
        "GAITLAB_EVAL_CHUNK_SIZE": "2",
        "GAITLAB_WATCHDOG_INTERVAL_S": "1",
        "PYTHONUNBUFFERED": "1",
    }
    upgrade(url)
    database = Database(url)
    with database.write() as session:
        auth.ensure_admin(session, token=admin_token)
        ana = auth.create_user(session, "ana")
        _, token = auth.issue_token(session, ana, "laptop")
    database.dispose()
    api_log, worker_log = tmp_path / "api.log", tmp_path / "worker.log"
    settings = Settings(_env_file=None, queue=env["GAITLAB_QUEUE"])
    processes = []
    share = ""
    try:
        with api_log.open("wb") as out:
            processes.append(
                subprocess.Popen(
                    [sys.executable, "-m", "backend.cli", "api", "--port", str(port)],
                    cwd=ROOT,
                    env=env,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                )  # fmt: skip
            )
        with worker_log.open("wb") as out:
            processes.append(
                subprocess.Popen(
                    worker_command(settings, 1, "prefork", "logs@%h"),
                    cwd=ROOT,
                    env=env,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                )  # fmt: skip
            )
        base = f"http://127.0.0.1:{port}"
        header = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=base, timeout=60) as http:
            wait_for(lambda: http.get("/api/health").status_code == 200, "the API")
            assert http.get("/", params={"token": token}).status_code == 200  # the dashboard
            run = http.post("/api/runs", json=RUN, headers=header).json()
            rid = run["id"]
            # the dashboard's event stream: the credential in the query; ends with the run
            with http.stream(
                "GET", f"/api/runs/{rid}/events", params={"access_token": token},
                timeout=httpx.Timeout(60, read=240),
            ) as stream:  # fmt: skip
                body = "".join(stream.iter_text())
            assert "COMPLETED" in body, body[-500:]
            share = http.post(f"/api/runs/{rid}/shares", headers=header).json()["token"]
            assert http.get(f"/share/{share}").status_code == 200
            assert http.get(f"/api/share/{share}").status_code == 200
            events = http.get(f"/api/runs/{rid}/events", params={"access_token": share})
            assert events.status_code == 200
            admin = {"access_token": admin_token}
            assert http.get("/api/runs", params=admin).status_code == 200
            wrong = {"access_token": token[:-2] + "xx"}
            assert http.get(f"/api/runs/{rid}", params=wrong).status_code == 401
            assert http.get("/api/runs", headers={"Authorization": f"Bearer {share}x"}).is_error
        wait_for(  # the worker records the best gait when the run ends
            lambda: "record_best" in worker_log.read_text(errors="replace"), "the recording"
        )
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                process.kill()
        if name is not None:
            drop_pg_database(name)
    logs = {
        "api": api_log.read_text(errors="replace"),
        "worker": worker_log.read_text(errors="replace"),
    }
    # the logs are there to be read: requests with their query strings, the run's tasks
    assert f"GET /api/runs/{rid}/events?access_token=[redacted]" in logs["api"]
    assert "GET /share/[redacted]" in logs["api"]
    assert "gaitlab.tell_generation" in logs["worker"]
    for where, text in logs.items():
        for secret in (token, share, admin_token, password, token[:-2] + "xx"):
            assert secret[4:] not in text, f"a secret in the {where} log"
