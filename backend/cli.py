"""`gaitlab`: the service's commands, and the science commands of worker.sim / worker.optimize.

gaitlab up                      API + worker + watchdog on the embedded default
gaitlab api | worker | migrate  the pieces one at a time (docker-compose uses these)
gaitlab submit / runs / watch / pause / resume / cancel / download   through the API
gaitlab admin users | create-user NAME | token NAME
gaitlab backup FILE | restore FILE   a consistent copy of the database, and back
gaitlab simulate | model | optimize | report    the science (see their --help)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import threading
import webbrowser
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from catalogue.runs import RUN_STATES
from worker.argtypes import positive_int

SCIENCE = {
    "simulate": ("worker.sim.cli", "simulate_main", "run one rollout of the simulation"),
    "model": ("worker.sim.cli", "model_main", "write the compiled model (MJCF)"),
    "optimize": ("worker.optimize.cli", "optimize_main", "optimize a gait locally (CMA-ES)"),
    "report": ("worker.optimize.cli", "report_main", "report on a local optimization"),
}
DEFAULT_URL = "http://127.0.0.1:8000"


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def fail(message: str, code: int = 2) -> int:
    print(f"gaitlab: {' '.join(str(message).split())}", file=sys.stderr)
    return code


# ---------------------------------------------------------------------- running the service
def admin_token_file(settings: Any) -> Path:
    return Path(settings.var_dir) / "admin-token"


def local_admin(settings: Any) -> str:
    """The local admin's token: GAITLAB_ADMIN_TOKEN, or one kept (mode 0600) under var/."""
    from backend.auth import service as auth
    from backend.db import database_for

    database = database_for(settings)
    path = admin_token_file(settings)
    try:
        with database.write() as session:
            if settings.admin_token:
                auth.ensure_admin(session, token=settings.admin_token)
                return str(settings.admin_token)
            if path.exists():
                token = path.read_text().strip()
                principal = auth.authenticate(session, token)
                if principal is not None and principal.is_admin:
                    return token
            token = auth.ensure_admin(session, token=None) or ""
    finally:
        database.dispose()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(token + "\n")
    path.chmod(0o600)
    return token


def worker_command(
    settings: Any,
    concurrency: int | None = None,
    pool: str = "prefork",
    name: str | None = None,
    *,
    queue: str | None = None,
    loglevel: str = "INFO",
) -> list[str]:
    """The Celery worker command line every way of starting a worker shares (`gaitlab worker`,
    `gaitlab up`, the end-to-end tests and benchmarks)."""
    command = [
        sys.executable,
        "-m",
        "celery",
        "-A",
        "worker.celery_app:app",
        "worker",
        f"--loglevel={loglevel}",
        "-Q",
        queue or settings.queue,  # settings may be None when the queue is given
        "--pool",
        pool,
        "--without-gossip",
        "--without-mingle",
        "--without-heartbeat",
        "-n",
        name or f"gaitlab-{os.getpid()}@%h",
    ]
    if concurrency:
        command += ["--concurrency", str(concurrency)]
    return command


def cmd_migrate(args: argparse.Namespace) -> int:
    from backend.db import upgrade
    from backend.settings import get_settings

    settings = get_settings()
    upgrade(str(settings.database_url), args.revision)
    print(f"database at {args.revision}")
    if settings.admin_token:  # docker-compose: the admin whose token the operator chose
        local_admin(settings)
        print("admin token from GAITLAB_ADMIN_TOKEN is valid")
    return 0


def _uvicorn(settings: Any, host: str, port: int) -> None:
    import uvicorn

    from backend.app import create_app

    class Server(uvicorn.Server):
        """uvicorn, ending the event streams first when it shuts down: a graceful shutdown
        waits for every open response, and an event stream stays open while its run goes on,
        so a restart would otherwise wait for the runs being watched to finish."""

        async def shutdown(self, sockets: Any = None) -> None:
            app.state.ctx.hub.close()
            await super().shutdown(sockets)

    app = create_app(settings)
    config = uvicorn.Config(app, host=host, port=port, log_level="info", proxy_headers=True)
    Server(config).run()


def cmd_api(args: argparse.Namespace) -> int:
    from backend.settings import get_settings

    settings = get_settings().model_copy(update={"host": args.host or get_settings().host})
    settings.check_bind()
    _uvicorn(settings, settings.host, args.port or settings.port)
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from backend.settings import get_settings

    command = worker_command(get_settings(), args.concurrency, args.pool, args.name)
    os.execv(command[0], command)  # replaces this process (signals go to Celery)
    return 0  # pragma: no cover


def cmd_up(args: argparse.Namespace) -> int:
    from backend.db import upgrade
    from backend.settings import get_settings

    base = get_settings()
    settings = base.model_copy(
        update={"host": args.host or base.host, "port": args.port or base.port}
    )
    try:
        settings.check_bind()
    except ValueError as exc:
        return fail(str(exc))
    upgrade(str(settings.database_url))
    token = local_admin(settings)
    env = dict(os.environ)
    env.update(
        {
            "GAITLAB_VAR_DIR": str(settings.var_dir),
            "GAITLAB_DATABASE_URL": str(settings.database_url),
            "GAITLAB_BROKER_URL": str(settings.broker_url),
        }
    )
    worker = subprocess.Popen(worker_command(settings, args.workers), env=env)
    url = f"http://{'127.0.0.1' if settings.host in ('0.0.0.0', '::') else settings.host}:{settings.port}/"
    print(f"gaitlab is starting at {url}")
    print(f"admin token: {token}")
    print(f"  export GAITLAB_URL={url.rstrip('/')} GAITLAB_TOKEN={token}")
    if not args.no_browser:
        threading.Timer(2.0, _open_browser, args=(url,)).start()
    try:
        _uvicorn(settings, settings.host, settings.port)
    finally:
        worker.terminate()
        try:
            worker.wait(timeout=30)
        except subprocess.TimeoutExpired:
            worker.kill()
    return 0


def _open_browser(url: str) -> None:
    with contextlib.suppress(Exception):  # no browser here: the URL was printed
        webbrowser.open(url)


def cmd_admin(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from backend.auth import service as auth
    from backend.db import database_for
    from backend.models import User
    from backend.settings import get_settings

    database = database_for(get_settings())
    try:
        with database.write() as session:
            if args.admin_command == "users":
                for user in session.scalars(select(User).order_by(User.id)):
                    print(f"{user.id}\t{user.name}\t{'admin' if user.is_admin else 'user'}")
                return 0
            if args.admin_command == "create-user":
                try:
                    user = auth.create_user(session, args.name, is_admin=args.admin)
                except auth.NameTaken:
                    return fail(f"a user named {args.name!r} exists", 1)
            else:
                found = session.scalar(select(User).where(User.name == args.name))
                if found is None:
                    return fail(f"no user named {args.name!r}", 1)
                user = found
            _, token = auth.issue_token(session, user, args.label)
            print(token)
            return 0
    finally:
        database.dispose()


def cmd_backup(args: argparse.Namespace) -> int:
    from backend import backup
    from backend.settings import get_settings

    try:
        print(backup.backup(str(get_settings().database_url), Path(args.file), force=args.force))
    except backup.BackupError as exc:
        return fail(f"backup: {exc}", 1)
    return 0


def cmd_restore(args: argparse.Namespace) -> int:
    from backend import backup
    from backend.settings import get_settings

    try:
        print(backup.restore(Path(args.file), str(get_settings().database_url), force=args.force))
    except backup.BackupError as exc:
        return fail(f"restore: {exc}", 1)
    return 0


# ---------------------------------------------------------------------- through the API
def api_client(args: argparse.Namespace) -> Any:
    from backend.client import Client

    token = args.token or os.environ.get("GAITLAB_TOKEN")
    if not token:
        from backend.settings import get_settings

        path = admin_token_file(get_settings())
        token = path.read_text().strip() if path.exists() else None
    if not token:
        raise UsageError("no token: pass --token or set GAITLAB_TOKEN")
    return Client(args.url or os.environ.get("GAITLAB_URL") or DEFAULT_URL, token)


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def cmd_submit(args: argparse.Namespace) -> int:
    config: dict[str, Any] = {}
    if args.file:
        try:
            config = json.loads(Path(args.file).read_text())
        except (OSError, ValueError) as exc:
            raise UsageError(f"{args.file}: {exc}") from None
        if not isinstance(config, dict):
            raise UsageError(f"{args.file}: expected a JSON object")
    if args.preset:
        config["preset"] = args.preset
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE")
        config[key] = _value(value)
    if "preset" not in config:
        raise UsageError("give a preset (--preset NAME); `gaitlab presets` lists them")
    with api_client(args) as api:
        run = api.submit(config)
        print(run["id"])
        if args.watch:
            return watch(api, run["id"])
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    from catalogue import PRESETS

    for preset in PRESETS.values():
        print(f"{preset.name}\t{preset.description}")
    return 0


def cmd_runs(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    with api_client(args) as api:
        page = api.runs(state=args.state, preset=args.preset, owner=args.owner, limit=args.limit)
    table = Table("id", "name", "state", "preset", "owner", "generation", "best cost", "created")
    for run in page["items"]:
        progress = run["progress"]
        best = "" if run["best_cost"] is None else f"{run['best_cost']:.4g}"
        table.add_row(
            str(run["id"]),
            run["name"],
            run["state"],
            run["preset"],
            run["owner"]["name"],
            f"{progress['generation']}/{progress['max_generations']}",
            best,
            run["created_at"][:19].replace("T", " "),
        )
    Console().print(table)
    print(f"{len(page['items'])} of {page['total']} runs")
    return 0


def watch(api: Any, run_id: int) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    run = api.run(run_id)
    total = run["progress"]["max_generations"]
    state = run["state"]
    with Progress(
        TextColumn("run {task.fields[run]} {task.fields[state]}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("best {task.fields[best]}"),
        TimeElapsedColumn(),
    ) as bar:
        task = bar.add_task(
            "run",
            total=total,
            completed=run["progress"]["generation"],
            run=run_id,
            state=state,
            best=_cost(run["best_cost"]),
        )
        for event in api.events(run_id):
            if event.kind == "generation":
                bar.update(
                    task,
                    completed=event.data["progress"]["generation"],
                    best=_cost(event.data["best_cost"]),
                )
            elif event.kind == "state":
                state = event.data["state"]
                bar.update(task, state=state)
    final = api.run(run_id)
    print(
        f"run {run_id} {final['state']}"
        + (f" ({final['stop_reason']})" if final["stop_reason"] else "")
        + (f": {final['error']}" if final["error"] else "")
        + f", best cost {_cost(final['best_cost'])}"
    )
    return 0 if final["state"] == "COMPLETED" else 1


def _cost(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def cmd_watch(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        return watch(api, args.run)


def _action(name: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        with api_client(args) as api:
            result = getattr(api, name)(args.run)
        print(f"run {result['id']} {result['state']}")
        return 0

    return run


def cmd_download(args: argparse.Namespace) -> int:
    with api_client(args) as api:
        if args.what == "best":
            content = json.dumps(api.best(args.run), indent=2).encode()
            default = f"run-{args.run}-best.json"
        elif args.what == "history":
            content = api.export(args.run, args.format)
            default = f"run-{args.run}-history.{args.format}"
        elif args.what == "recording":
            content = json.dumps(api.recording(args.run)).encode()
            default = f"run-{args.run}-recording.json"
        else:
            content = api.model(args.run).encode()
            default = f"run-{args.run}.xml"
    if args.output == "-":
        sys.stdout.buffer.write(content)
        return 0
    path = Path(args.output or default)
    path.write_bytes(content)
    print(path)
    return 0


# ---------------------------------------------------------------------- the parser
def build_parser() -> Parser:
    parser = Parser(
        prog="gaitlab", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    def client_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--url", help=f"the API (default $GAITLAB_URL or {DEFAULT_URL})")
        p.add_argument(
            "--token", help="an API token (default $GAITLAB_TOKEN, else the local admin's)"
        )

    def run_id(p: argparse.ArgumentParser) -> None:
        p.add_argument("run", type=positive_int, help="the run's id")

    p = sub.add_parser("up", help="start the API, a worker and the watchdog (embedded default)")
    p.add_argument("--host", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=positive_int, help="port (default 8000)")
    p.add_argument("--workers", type=positive_int, help="worker processes (default: all cores)")
    p.add_argument("--no-browser", action="store_true", help="do not open the dashboard")
    p.set_defaults(func=cmd_up)

    p = sub.add_parser("api", help="serve the API and dashboard only")
    p.add_argument("--host")
    p.add_argument("--port", type=positive_int)
    p.set_defaults(func=cmd_api)

    p = sub.add_parser("worker", help="run a Celery worker (with its watchdog)")
    p.add_argument("--concurrency", type=positive_int)
    p.add_argument("--pool", default="prefork", choices=["prefork", "solo", "threads"])
    p.add_argument(
        "--name", default="gaitlab@%h", help="the Celery node name (default gaitlab@%%h)"
    )
    p.set_defaults(func=cmd_worker)

    p = sub.add_parser("migrate", help="bring the database schema up to date")
    p.add_argument("--revision", default="head")
    p.set_defaults(func=cmd_migrate)

    p = sub.add_parser("admin", help="manage users and tokens directly in the database")
    admin = p.add_subparsers(
        dest="admin_command", metavar="ACTION", required=True, parser_class=Parser
    )
    admin.add_parser("users", help="list users")
    q = admin.add_parser("create-user", help="create a user and print a token for it")
    q.add_argument("name")
    q.add_argument("--admin", action="store_true")
    q.add_argument("--label", default="created with gaitlab admin")
    q = admin.add_parser("token", help="print a new token for a user")
    q.add_argument("name")
    q.add_argument("--label", default="created with gaitlab admin")
    p.set_defaults(func=cmd_admin)

    p = sub.add_parser(
        "backup", help="write a consistent copy of the database to FILE (while it runs)"
    )
    p.add_argument("file", metavar="FILE")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_backup)

    p = sub.add_parser(
        "restore", help="replace the database by the backup FILE (API and workers stopped)"
    )
    p.add_argument("file", metavar="FILE")
    p.add_argument(
        "--force", action="store_true", help="replace a database that holds users or runs"
    )
    p.set_defaults(func=cmd_restore)

    p = sub.add_parser("presets", help="list the presets")
    p.set_defaults(func=cmd_presets)

    p = sub.add_parser("submit", help="submit a run; prints its id")
    p.add_argument("--preset")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a run option (JSON value)")
    p.add_argument("--file", help="a JSON file of run options")
    p.add_argument("--watch", action="store_true", help="then watch it")
    client_options(p)
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("runs", help="list runs")
    p.add_argument(
        "--state",
        action="append",
        choices=RUN_STATES,
    )
    p.add_argument("--preset")
    p.add_argument("--owner")
    p.add_argument("--limit", type=positive_int, default=20)
    client_options(p)
    p.set_defaults(func=cmd_runs)

    p = sub.add_parser("watch", help="a live progress bar of a run")
    run_id(p)
    client_options(p)
    p.set_defaults(func=cmd_watch)

    for name in ("pause", "resume", "cancel"):
        p = sub.add_parser(name, help=f"{name} a run")
        run_id(p)
        client_options(p)
        p.set_defaults(func=_action(name))

    p = sub.add_parser(
        "download", help="download a run's best parameters, history, recording or model"
    )
    run_id(p)
    p.add_argument("--what", choices=["best", "history", "recording", "model"], default="best")
    p.add_argument("--format", choices=["csv", "json"], default="csv", help="for --what history")
    p.add_argument("-o", "--output", help="file to write ('-' for stdout)")
    client_options(p)
    p.set_defaults(func=cmd_download)

    for name, (_module, _function, text) in SCIENCE.items():
        sub.add_parser(name, help=text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SCIENCE:
        module_name, function, _ = SCIENCE[argv[0]]
        import importlib

        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            return fail(f"{argv[0]} is not available: {exc}", 1)
        return int(getattr(module, function)(argv[1:]) or 0)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return 2
        return int(args.func(args) or 0)
    except UsageError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        return 130
    except Exception as exc:
        from backend.client import ApiError

        if isinstance(exc, ApiError):
            fields = "; ".join(f"{e['field']}: {e['reason']}" for e in exc.errors)
            return fail(f"{exc.status}: {fields or exc.detail}", 1)
        import httpx

        if isinstance(exc, httpx.HTTPError):
            return fail(f"cannot reach the API: {exc}", 1)
        raise


if __name__ == "__main__":
    sys.exit(main())
