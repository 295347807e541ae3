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
        ["compare"],
        ["compare", "3", "x"],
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


def test_compare_prints_runs_side_by_side_and_only_what_differs(server, env, capsys) -> None:  # type: ignore[no-untyped-def]
    from backend.models import Run
    from backend.runs import pipeline
    from tests.service.factories import grow_history

    url, token = server
    common = ["--url", url, "--token", token]
    ids = []
    for effort in ("metabolic", "torque"):
        base = ["submit", "--preset", "walk-1.0", "--set", "seed=4", "--set", f"effort={effort}"]
        assert cli.main([*base, "--set", f'name="{effort} run"', *common]) == 0
        ids.append(int(capsys.readouterr().out))
    database = database_for(env)
    grow_history(database, ids[1], 2)
    human = {"score": 47.0, "band_coverage": {"hip": 0.71, "knee": 0.39, "ankle": 0.17}}
    with database.write() as session:
        best = session.get(Run, ids[1]).best_generation
        document = {"metrics": {"stride_length_m": 1.5, "mean_speed": 1.2}, "human": human}
        pipeline.store_recording(session, ids[1], best, 2.0, document, kept=3)
    database.dispose()
    a, b = map(str, ids)

    assert cli.main(["compare", b, a, *common]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    header = next(line for line in lines if "torque run" in line)
    assert header.index("torque run") < header.index("metabolic run")  # the order asked
    stride = next(line for line in lines if "stride length" in line)
    assert "1.50 m" in stride and stride.count(" - ") >= 1  # the unrecorded run has none
    assert "71 % / 39 % / 17 %" in next(line for line in lines if "in band" in line)
    assert "47" in next(line for line in lines if "human-likeness" in line)
    assert "none" in next(line for line in lines if "│ fall" in line).split("│")[2]
    assert "none" not in next(line for line in lines if "│ fall" in line).split("│")[3]
    differs = [line for line in lines if "│" in line and ("effort" in line or "seed" in line)]
    assert any("torque" in line and "metabolic" in line for line in differs), out
    assert not [line for line in lines if "│ seed" in line or "│ popsize" in line], out
    assert "1 configuration field differs" in out

    assert cli.main(["compare", a, b, "--json", *common]) == 0
    body = json.loads(capsys.readouterr().out)
    assert [r["run"]["id"] for r in body["runs"]] == ids
    assert body["differences"] == [{"field": "effort", "values": ["metabolic", "torque"]}]

    for argv, said in (
        ([a, a], f"422: runs: run {a} is given more than once"),
        ([a], "422: runs: a comparison takes 2 to 8 runs, got 1"),
        ([a, "99999"], "404: runs: run 99999 not found"),
    ):
        assert cli.main(["compare", *argv, *common]) == 1
        assert one_line_error(capsys).strip() == f"gaitlab: {said}"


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


def test_worker_says_where_its_work_comes_from_without_a_password(env, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from backend.cli import serving

    started: list[list[str]] = []
    monkeypatch.setattr(serving.os, "execv", lambda path, argv: started.append(argv))
    assert cli.main(["worker", "--concurrency", "1"]) == 0
    out = capsys.readouterr().out
    assert started and "worker.celery_app:app" in started[0]
    # the embedded default: a file and a folder that only this machine shares
    assert f"database {env.database_url}" in out and str(env.broker_folder) in out
    assert "the database and the broker are on this machine's disk" in out
    assert "GAITLAB_BROKER_URL" in out

    monkeypatch.setenv("GAITLAB_DATABASE_URL", "postgresql+psycopg://gaitlab:s3cret@10.0.0.5/gl")
    monkeypatch.setenv("GAITLAB_BROKER_URL", "redis://:hunter2@10.0.0.5:6379/0")
    get_settings.cache_clear()
    assert cli.main(["worker"]) == 0
    out = capsys.readouterr().out
    assert "@10.0.0.5/gl" in out and "broker redis://:[redacted]@10.0.0.5:6379/0" in out
    assert "event wake-ups redis://:[redacted]@10.0.0.5:6379/0" in out  # the broker's
    assert "s3cret" not in out and "hunter2" not in out
    assert "this machine's disk" not in out


HOSTILE = "[link=https://evil.example]click[/link] \x1b]8;;https://evil.example\x07x\x1b]8;;\x07 \x1b[31mred\u202e"
LONG = "a-very-long-run-label-" + "x" * 100


def test_listings_print_user_text_as_text_at_full_width(server, capsys) -> None:  # type: ignore[no-untyped-def]
    url, token = server
    common = ["--url", url, "--token", token]
    for name in (HOSTILE, LONG):
        assert (
            cli.main(
                ["submit", "--preset", "walk-1.0", "--set", f"name={json.dumps(name)}", *common]
            )
            == 0
        )
    capsys.readouterr()
    assert cli.main(["runs", *common]) == 0
    out = capsys.readouterr().out
    assert not any(c in out for c in "\x1b\x07\u202e"), repr(out)  # no escape reaches a terminal
    assert "[link=https://evil.example]click[/link]" in out  # markup printed, not interpreted
    assert any(LONG in line for line in out.splitlines()), out  # piped: no column cut short
    assert "2 of 2 runs" in out


def test_listings_are_machine_readable(server, capsys) -> None:  # type: ignore[no-untyped-def]
    import csv
    import io

    url, token = server
    common = ["--url", url, "--token", token]
    assert (
        cli.main(
            ["submit", "--preset", "walk-1.0", "--set", f"name={json.dumps(HOSTILE)}", *common]
        )
        == 0
    )
    run_id = int(capsys.readouterr().out)
    assert cli.main(["runs", "--json", *common]) == 0
    items = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in items] == [run_id] and items[0]["name"] == HOSTILE  # the API's objects
    for fmt, delimiter in (("csv", ","), ("tsv", "\t")):
        assert cli.main(["runs", "--format", fmt, *common]) == 0
        rows = list(csv.reader(io.StringIO(capsys.readouterr().out), delimiter=delimiter))
        assert rows[0][:3] == ["id", "name", "state"] and len(rows) == 2  # no footer
        assert rows[1][0] == str(run_id) and "\x1b" not in rows[1][1] and "[link=" in rows[1][1]
    assert cli.main(["presets", "--json"]) == 0
    presets = json.loads(capsys.readouterr().out)
    assert "walk-1.25" in [p["name"] for p in presets] and {"gait", "planar"} <= set(presets[0])
    assert cli.main(["presets", "--format", "tsv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split("\t")[0] == "name" and any(
        line.startswith("walk-1.25\t") for line in lines
    )
    assert cli.main(["admin", "users", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0] == {"id": 1, "name": "admin", "is_admin": True}


def test_error_lines_carry_no_control_characters(env, capsys) -> None:  # type: ignore[no-untyped-def]
    assert cli.main(["admin", "token", "bob\x1b[2J\rmallory"]) == 1
    err = one_line_error(capsys)
    assert "\x1b" not in err and "\r" not in err and "mallory" in err
    assert cli.fail("run 'x\x1b]8;;http://e\x07y\u202e' failed") == 2
    err = one_line_error(capsys)
    assert err == "gaitlab: run 'x]8;;http://ey' failed\n"


def test_port_help_names_the_environment_variable(capsys) -> None:  # type: ignore[no-untyped-def]
    for command in ("up", "api"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "$GAITLAB_PORT" in out and "$GAITLAB_HOST" in out, out


def test_up_reports_a_taken_port_first_in_one_line(env, capsys) -> None:  # type: ignore[no-untyped-def]
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for command in ("up", "api"):
            argv = [command, "--port", str(port)] + (["--no-browser"] if command == "up" else [])
            assert cli.main(argv) == 1
            captured = capsys.readouterr()
            assert captured.out == ""  # no token printed, nothing started
            err = captured.err
            assert err.count("\n") == 1 and f"port {port} on 127.0.0.1 is taken" in err, err
            assert "GAITLAB_PORT" in err
    assert not cli.admin_token_file(env).exists()  # not even the admin was created


def test_up_opens_the_signed_in_dashboard_and_stops_its_worker(env, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import sys

    from backend.cli import serving

    opened: list[str] = []
    started: list[object] = []

    class FakeServer:
        should_exit = False

        def run(self) -> None:
            deadline = time.monotonic() + 20
            while not opened and time.monotonic() < deadline:
                time.sleep(0.05)

    def fake_worker_command(*_args, **_kwargs):  # type: ignore[no-untyped-def]
        return [sys.executable, "-c", "import time; time.sleep(60)"]

    real_popen = serving.subprocess.Popen

    def popen(*args, **kwargs):  # type: ignore[no-untyped-def]
        process = real_popen(*args, **kwargs)
        started.append(process)
        return process

    monkeypatch.setattr(serving, "make_server", lambda *a: FakeServer())
    monkeypatch.setattr(serving, "worker_command", fake_worker_command)
    monkeypatch.setattr(serving.subprocess, "Popen", popen)
    monkeypatch.setattr(serving.webbrowser, "open", opened.append)
    assert cli.main(["up", "--port", str(free_port())]) == 0
    token = cli.admin_token_file(env).read_text().strip()
    assert opened and opened[0].endswith(f"/?token={token}"), opened
    assert f"/?token={token}" in capsys.readouterr().out
    (worker,) = started
    assert worker.poll() is not None  # type: ignore[attr-defined]


def test_submit_a_template(server, capsys) -> None:  # type: ignore[no-untyped-def]
    url, token = server
    common = ["--url", url, "--token", token]
    argv = ["submit", "--template", "discover-walk", "--set", "target_speed=1.4", *common]
    assert cli.main(argv) == 0
    run_id = int(capsys.readouterr().out.strip())
    from backend.client import Client

    with Client(url, token) as api:
        run = api.run(run_id)
    assert run["preset"] == "walk-1.25" and run["config"]["template"] == "discover-walk"
    act = ", min. activation"
    assert [s["name"] for s in run["stages"]] == [
        "planar bootstrap 3 s" + act,
        "planar bootstrap 5 s" + act,
        "planar paper 10 s" + act,
        "bootstrap 3 s" + act,
        "bootstrap 5 s" + act,
        "paper 10 s" + act,
        "paper 20 s" + act,
        "paced 20 s" + act,
        "paper 20 s",
        "paced 20 s",
        "paced 20 s",
        "paced 20 s",
    ]
    assert {s["target_speed"] for s in run["stages"]} == {1.4}
    assert [s["sigma0"] for s in run["stages"]] == [0.6, 0.4, 0.2, 0.4, 0.3, 0.2, 0.12, 0.05] + [
        0.08,
        0.05,
        0.05,
        0.04,
    ]
    assert [s["effort"] for s in run["stages"]] == ["activation"] * 8 + ["metabolic"] * 4
    assert run["config"]["start_values"] == {"K_trunk": 8.0, "theta_ref": 0.0, "G_HFL": 2.0}
    assert run["config"]["model"] == 3  # the template's model revision
    # the model revision is a run field: `--set model=N`, for every stage
    for argv, model in [
        (["--template", "discover-walk", "--set", "model=2"], 2),
        (["--preset", "walk-1.25", "--set", "model=3"], 3),
    ]:
        assert cli.main(["submit", *argv, *common]) == 0
        with Client(url, token) as api:
            submitted = api.run(int(capsys.readouterr().out.strip()))
        assert (submitted["config"]["model"], submitted["sim"]["model"]) == (model, model)
    # a run field given applies to every stage, the template's own values otherwise
    argv = ["submit", "--template", "re-tune", "--set", "generations=2", *common]
    assert cli.main(argv) == 0
    with Client(url, token) as api:
        run = api.run(int(capsys.readouterr().out.strip()))
    assert [(s["generations"], s["duration"]) for s in run["stages"]] == [(2, 10.0), (2, 20.0)]
    assert run["progress"]["max_generations"] == 4
    # bad input: one line naming the field, a non-zero exit, nothing stored
    for argv, field in [
        (["--template", "discover-nothing"], "template"),
        (["--template", "discover-walk", "--set", "target_speed=9"], "target_speed"),
        (
            ["--preset", "walk-1.0", "--set", 'stages=[{"duration": 0.5}, {"popsize": 1}]'],
            "stages.1.popsize",
        ),
        (["--preset", "walk-1.0", "--set", 'stages=[{"until": "never"}]'], "stages.0.until"),
        (["--preset", "walk-1.0", "--set", "stages=[]"], "stages"),
        (["--preset", "walk-1.0", "--set", "model=9"], "model"),
        (
            ["--preset", "walk-1.0", "--set", 'stages=[{}, {"planar": true}]'],
            "stages.1.planar",
        ),
    ]:
        assert cli.main(["submit", *argv, *common]) == 1, argv
        assert field in one_line_error(capsys), argv
    assert cli.main(["submit", "--set", "popsize=4", *common]) == 2
    assert "--template" in one_line_error(capsys)
    assert cli.main(["runs", "--json", *common]) == 0
    # the two template runs and the two of a model revision given
    assert len(json.loads(capsys.readouterr().out)) == 4
    assert cli.main(["templates", "--json", *common]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [t["name"] for t in listed] == ["discover-walk", "discover-run", "re-tune"]


def test_organise_runs_from_the_command_line(server, env, capsys, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from backend.models import Run
    from tests.service.factories import grow_history

    url, token = server
    common = ["--url", url, "--token", token]
    ids = []
    for name in ("metabolic", "torque"):
        base = ["submit", "--preset", "walk-1.0", "--set", f'name="{name}"']
        assert cli.main([*base, *common]) == 0
        ids.append(int(capsys.readouterr().out))
    a, b = map(str, ids)
    assert cli.main(["rename", a, "metabolic, seed 3", *common]) == 0
    assert "metabolic, seed 3" in capsys.readouterr().out
    assert cli.main(["tag", a, "--add", "Effort", "--add", "walk", *common]) == 0
    assert capsys.readouterr().out.strip() == "effort, walk"
    assert cli.main(["tag", b, "--add", "effort", *common]) == 0
    assert cli.main(["tag", a, "--remove", "walk", "--add", "seed:3", *common]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "effort, seed:3"
    notes = tmp_path / "notes.md"
    notes.write_text("Knee too *straight*.\n")
    assert cli.main(["notes", a, "--file", str(notes), *common]) == 0
    capsys.readouterr()
    assert cli.main(["notes", a, *common]) == 0
    assert capsys.readouterr().out == "Knee too *straight*.\n"

    def listed(*argv: str) -> list[int]:
        assert cli.main(["runs", *argv, "--json", *common]) == 0
        return [r["id"] for r in json.loads(capsys.readouterr().out)]

    assert listed("--tag", "effort") == [ids[1], ids[0]]
    assert listed("--tag", "effort", "--tag", "seed:3") == [ids[0]]
    assert listed("--search", "straight") == [ids[0]]
    assert listed("--sort", "id") == ids
    assert cli.main(["runs", "--tag", "seed:3", *common]) == 0
    assert "effort, seed:3" in capsys.readouterr().out  # the table's tags column

    assert cli.main(["archive", b, *common]) == 0
    assert capsys.readouterr().out.strip() == f"run {b} archived"
    assert listed() == [ids[0]]
    assert listed("--archived") == [ids[1], ids[0]]
    assert listed("--archived", "only") == [ids[1]]
    assert cli.main(["archive", b, "--undo", *common]) == 0
    capsys.readouterr()

    database = database_for(env)
    grow_history(database, ids[0], 2)
    database.dispose()
    assert cli.main(["storage", a, "--json", *common]) == 0
    storage = json.loads(capsys.readouterr().out)[0]
    assert storage["candidates"]["rows"] == 8 and storage["total_bytes"] > 0
    assert cli.main(["storage", a, *common]) == 0
    assert f"run {a}:" in capsys.readouterr().out

    # deleting asks first; a script says --yes
    monkeypatch.setattr("sys.stdin", __import__("io").StringIO(""))
    assert cli.main(["delete", a, *common]) == 2
    assert "--yes" in one_line_error(capsys)
    assert cli.main(["delete", a, "--yes", *common]) == 0
    assert capsys.readouterr().out.strip() == f"run {a} deleted"
    assert listed("--archived") == [ids[1]]
    database = database_for(env)
    with database.read() as session:
        assert session.get(Run, ids[0]) is None
    database.dispose()
    assert cli.main(["delete", a, "--yes", *common]) == 1
    assert one_line_error(capsys).strip() == "gaitlab: 404: run not found"
    assert cli.main(["tag", b, "--add", "not ok", *common]) == 1
    assert "422: tags.1:" in one_line_error(capsys)


def test_admin_thin_thins_old_finished_runs(server, env, capsys) -> None:  # type: ignore[no-untyped-def]
    import datetime as dt

    from sqlalchemy import update

    from backend.models import Run
    from tests.service.factories import grow_history

    url, token = server
    assert cli.main(["submit", "--preset", "walk-1.0", "--url", url, "--token", token]) == 0
    rid = int(capsys.readouterr().out)
    database = database_for(env)
    grow_history(database, rid, 5, complete=True)
    with database.write() as session:
        old = dt.datetime.now(dt.UTC) - dt.timedelta(days=100)
        session.execute(update(Run).where(Run.id == rid).values(finished_at=old))
    database.dispose()
    assert cli.main(["admin", "thin"]) == 1  # off unless asked
    assert "GAITLAB_RETENTION_AFTER_DAYS" in one_line_error(capsys)
    assert (
        cli.main(["admin", "thin", "--after-days", "30", "--keep", "2", "--dry-run", "--json"]) == 0
    )
    assert json.loads(capsys.readouterr().out) == [{"run_id": rid, "candidates": 9}]
    assert cli.main(["admin", "thin", "--after-days", "30", "--keep", "2"]) == 0
    assert "9 candidates of 1 runs finished over 30 days ago removed" in capsys.readouterr().out
    assert cli.main(["admin", "thin", "--after-days", "30", "--keep", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == []
