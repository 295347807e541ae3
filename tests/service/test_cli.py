"""The gaitlab CLI against a real server (uvicorn on a free port, SQLite, no worker)."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import uvicorn

from backend import cli
from backend.app import create_app
from backend.auth import service as auth
from backend.db import database_for, upgrade
from backend.settings import Settings, get_settings


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Settings]:
    url = f"sqlite:///{tmp_path / 'cli.sqlite'}"
    monkeypatch.setenv("GAITLAB_DATABASE_URL", url)
    monkeypatch.setenv("GAITLAB_VAR_DIR", str(tmp_path / "var"))
    monkeypatch.delenv("GAITLAB_TOKEN", raising=False)
    monkeypatch.delenv("GAITLAB_URL", raising=False)
    get_settings.cache_clear()
    upgrade(url)
    yield get_settings()
    get_settings.cache_clear()


@pytest.fixture
def server(env: Settings) -> Iterator[tuple[str, str]]:
    database = database_for(env)
    with database.write() as session:
        token = auth.ensure_admin(session)
    port = free_port()
    config = uvicorn.Config(
        create_app(env, database), host="127.0.0.1", port=port, log_level="warning"
    )
    srv = uvicorn.Server(config)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    while not srv.started:
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", str(token)
    srv.should_exit = True
    thread.join(10)
    database.dispose()


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.startswith("gaitlab: ") and err.count("\n") == 1, err
    return err


@pytest.mark.parametrize(
    "argv",
    [
        ["bogus"],
        ["watch", "abc"],
        ["watch", "0"],
        ["submit", "--set", "popsize"],
        ["download", "1", "--what", "nothing"],
        ["admin"],
        ["runs", "--state", "SLEEPING"],
    ],
)
def test_bad_input_is_one_line_and_non_zero(argv, capsys, env) -> None:  # type: ignore[no-untyped-def]
    assert cli.main(argv) != 0
    one_line_error(capsys)


def test_admin_commands(env, capsys) -> None:  # type: ignore[no-untyped-def]
    assert cli.main(["admin", "create-user", "ana"]) == 0
    token = capsys.readouterr().out.strip()
    assert token.startswith("gla_")
    assert cli.main(["admin", "create-user", "ana"]) == 1
    one_line_error(capsys)
    assert cli.main(["admin", "token", "ana"]) == 0
    assert capsys.readouterr().out.strip() != token
    assert cli.main(["admin", "token", "nobody"]) == 1
    one_line_error(capsys)
    assert cli.main(["admin", "users"]) == 0
    assert "ana" in capsys.readouterr().out


def test_local_admin_token_is_kept_and_reused(env) -> None:  # type: ignore[no-untyped-def]
    first = cli.local_admin(env)
    assert cli.local_admin(env) == first
    path = cli.admin_token_file(env)
    assert path.read_text().strip() == first and path.stat().st_mode & 0o777 == 0o600


def test_public_bind_refuses_without_auth(env, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    assert cli.main(["up", "--host", "0.0.0.0", "--no-browser"]) == 2
    assert "GAITLAB_ADMIN_TOKEN" in one_line_error(capsys)
    with pytest.raises(ValueError):
        Settings(_env_file=None, host="0.0.0.0").check_bind()
    Settings(_env_file=None, host="0.0.0.0", admin_token="gla_" + "x" * 30).check_bind()
    Settings(_env_file=None).check_bind()  # 127.0.0.1 needs nothing


def test_submit_list_cancel_download_watch(server, capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]
    url, token = server
    common = ["--url", url, "--token", token]
    assert (
        cli.main(
            [
                "submit",
                "--preset",
                "planar-walk-1.25",
                "--set",
                "popsize=4",
                "--set",
                'name="cli run"',
                *common,
            ]
        )
        == 0
    )
    run_id = int(capsys.readouterr().out.strip())
    config = tmp_path / "run.json"
    config.write_text(json.dumps({"preset": "walk-1.0", "generations": 2}))
    assert cli.main(["submit", "--file", str(config), *common]) == 0
    capsys.readouterr()
    assert cli.main(["submit", "--preset", "walk-1.0", "--set", "popsize=1", *common]) == 1
    assert "popsize" in one_line_error(capsys)
    assert cli.main(["runs", *common]) == 0
    out = capsys.readouterr().out
    assert "cli run" in out and "2 of 2 runs" in out
    assert cli.main(["cancel", str(run_id), *common]) == 0
    assert capsys.readouterr().out.strip() == f"run {run_id} CANCELLED"
    assert cli.main(["cancel", str(run_id), *common]) == 1
    assert "409" in one_line_error(capsys)
    assert cli.main(["watch", str(run_id), *common]) == 1  # a cancelled run: the stream ends
    assert f"run {run_id} CANCELLED" in capsys.readouterr().out
    assert cli.main(["download", str(run_id), *common]) == 1
    assert "404" in one_line_error(capsys)
    target = tmp_path / "history.csv"
    assert cli.main(["download", str(run_id), "--what", "history", "-o", str(target), *common]) == 0
    assert target.read_text().startswith("index,best_cost")
    assert cli.main(["runs", "--url", url, "--token", "gla_wrong-token-0123456789"]) == 1
    assert "401" in one_line_error(capsys)
    assert cli.main(["runs", "--url", "http://127.0.0.1:9", "--token", token]) == 1
    assert "cannot reach" in one_line_error(capsys)


def test_science_commands_are_dispatched(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("worker.sim.cli")
    out = tmp_path / "model.xml"
    assert cli.main(["model", "export", "--planar", "--out", str(out)]) == 0
    assert out.read_text().lstrip().startswith("<mujoco")


def test_worker_command_takes_its_node_name_and_concurrency() -> None:
    from backend.cli import build_parser, worker_command
    from backend.settings import Settings

    args = build_parser().parse_args(["worker", "--name", "w1@%h", "--concurrency", "3"])
    command = worker_command(Settings(_env_file=None), args.concurrency, args.pool, args.name)
    assert command[command.index("-n") + 1] == "w1@%h"
    assert command[command.index("--concurrency") + 1] == "3"
    assert command[command.index("-Q") + 1] == "gaitlab"
    other = worker_command(None, name="x@%h", queue="q1")
    assert other[other.index("-Q") + 1] == "q1"
