"""Serving: `gaitlab up` (everything on the embedded default), `api`, `worker`, `migrate`.

`up` owns what it starts. The Celery worker runs in a session of its own, so that a signal to
`up`'s process group does not reach the worker's pool behind the worker's back; `up` stops it on
SIGINT, SIGTERM and SIGHUP alike: uvicorn shuts down gracefully, then the worker gets SIGTERM
(a warm shutdown) and, past the grace period, SIGKILL for its whole process group."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import webbrowser
from pathlib import Path
from typing import Any
from urllib.parse import quote

from backend.cli.common import fail, say
from worker.argtypes import positive_int

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
WORKER_GRACE_S = 30.0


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


def port_problem(host: str, port: int) -> str | None:
    """Why `host:port` cannot be listened on (taken, not allowed), or None when it can."""
    try:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        with socket.create_server((host, port), family=family):
            return None
    except OSError as exc:
        if exc.errno in (98, 48):  # EADDRINUSE (Linux, macOS)
            return f"port {port} on {host} is taken"
        return f"cannot listen on {host}:{port}: {exc.strerror or exc}"


def dashboard_url(settings: Any, token: str | None = None) -> str:
    """The dashboard's address, signed in with `token` (`/?token=…`) when one is given."""
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    host = f"[{host}]" if ":" in host else host
    url = f"http://{host}:{settings.port}/"
    return f"{url}?token={quote(token, safe='')}" if token else url


def cmd_migrate(args: argparse.Namespace) -> int:
    from backend.db import upgrade
    from backend.settings import get_settings

    settings = get_settings()
    upgrade(str(settings.database_url), args.revision)
    say(f"database at {args.revision}")
    if settings.admin_token:  # docker-compose: the admin whose token the operator chose
        local_admin(settings)
        if admin_token_works(settings):
            say("admin token from GAITLAB_ADMIN_TOKEN is valid")
        else:
            say(
                "admin token from GAITLAB_ADMIN_TOKEN was revoked and stays revoked: set a new value"
            )
    return 0


def admin_token_works(settings: Any) -> bool:
    """Whether GAITLAB_ADMIN_TOKEN signs in as an admin now."""
    from backend.auth import service as auth
    from backend.db import database_for

    database = database_for(settings)
    try:
        with database.read() as session:
            principal = auth.authenticate(session, str(settings.admin_token))
            return principal is not None and principal.is_admin
    finally:
        database.dispose()


def make_server(settings: Any, host: str, port: int) -> Any:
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
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level="info",
        proxy_headers=True,
        # an idle keep-alive connection is let go after 5 s, a request head may not exceed
        # 16 KiB, and at most 2,000 connections (event streams included) are served at once;
        # a head that never finishes has no timeout in uvicorn: put a reverse proxy with one
        # in front of a public deployment (README, "Reliability")
        timeout_keep_alive=5,
        h11_max_incomplete_event_size=16 * 1024,
        limit_concurrency=2000,
    )
    return Server(config)


def _settings(args: argparse.Namespace) -> Any:
    from backend.settings import get_settings

    base = get_settings()
    return base.model_copy(update={"host": args.host or base.host, "port": args.port or base.port})


def _refused_bind(settings: Any) -> int | None:
    """The exit status when the API may not or cannot bind its address, after saying why in
    one line; None when it can."""
    try:
        settings.check_bind()
    except ValueError as exc:
        return fail(str(exc))
    problem = port_problem(settings.host, settings.port)
    if problem:
        return fail(f"{problem}: choose another with --port or GAITLAB_PORT", 1)
    return None


def cmd_api(args: argparse.Namespace) -> int:
    settings = _settings(args)
    refused = _refused_bind(settings)
    if refused is not None:
        return refused
    make_server(settings, settings.host, settings.port).run()
    return 0


def worker_banner(settings: Any) -> list[str]:
    """What `gaitlab worker` says before it starts: the queue, database, broker and event
    wake-ups it serves (no password), and, when the database or the broker is the embedded
    default's file or folder, that only processes on this machine share it: a worker on
    another host started without GAITLAB_DATABASE_URL and GAITLAB_BROKER_URL would otherwise
    wait for ever on a queue of its own."""
    from backend.kit.redact import redact

    broker = str(settings.broker_url)
    on_disk = broker.startswith("filesystem")
    where = f"the folder {settings.broker_folder}" if on_disk else redact(broker)
    events = f", event wake-ups {redact(settings.redis_url)}" if settings.redis_url else ""
    lines = [
        f"worker: queue {settings.queue}, database {redact(str(settings.database_url))}, "
        f"broker {where}{events}"
    ]
    local = [name for name, here in (("database", settings.is_sqlite), ("broker", on_disk)) if here]
    if local:
        lines.append(
            f"worker: the {' and the '.join(local)} {'are' if len(local) > 1 else 'is'} on this "
            "machine's disk, shared only with processes here; a worker on another host needs "
            "GAITLAB_DATABASE_URL (PostgreSQL) and GAITLAB_BROKER_URL (Redis) of the API's "
            'servers (README, "Workers on other hosts")'
        )
    return lines


def cmd_worker(args: argparse.Namespace) -> int:
    from backend.settings import get_settings

    settings = get_settings()
    for line in worker_banner(settings):
        say(line)
    sys.stdout.flush()  # before exec replaces this process and its buffers
    command = worker_command(settings, args.concurrency, args.pool, args.name)
    os.execv(command[0], command)  # replaces this process (signals go to Celery)
    return 0  # pragma: no cover


def stop_worker(worker: subprocess.Popen[bytes], grace_s: float = WORKER_GRACE_S) -> None:
    """A warm shutdown (SIGTERM), then SIGKILL for the worker's process group past `grace_s`;
    either way no process of its group is left."""
    if worker.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            worker.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            worker.wait(timeout=grace_s)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(worker.pid, signal.SIGKILL)  # its pool, and the worker if it hung
    worker.wait()


def cmd_up(args: argparse.Namespace) -> int:
    from backend.db import upgrade

    settings = _settings(args)
    refused = _refused_bind(settings)  # before anything is printed or started
    if refused is not None:
        return refused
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
    server = make_server(settings, settings.host, settings.port)
    received: list[int] = []

    def stop(signum: int, _frame: Any) -> None:
        # uvicorn handles SIGINT and SIGTERM itself while it serves and, once shut down,
        # raises the signal again: it lands here instead of ending the process on the spot
        received.append(signum)
        server.should_exit = True

    previous = {sig: signal.signal(sig, stop) for sig in STOP_SIGNALS}
    opener: threading.Timer | None = None
    worker = subprocess.Popen(
        worker_command(settings, args.workers), env=env, start_new_session=True
    )
    try:
        url = dashboard_url(settings, token)
        say(f"gaitlab is starting at {dashboard_url(settings)}")
        say(f"open the dashboard, signed in as the admin: {url}")
        say(f"admin token: {token}")
        say(f"  export GAITLAB_URL={dashboard_url(settings).rstrip('/')} GAITLAB_TOKEN={token}")
        sys.stdout.flush()
        if not args.no_browser:
            opener = threading.Timer(2.0, _open_browser, args=(url,))
            opener.daemon = True
            opener.start()
        if not received:
            server.run()
    finally:
        if opener is not None:
            opener.cancel()
        stop_worker(worker)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 128 + received[0] if received else 0


def _open_browser(url: str) -> None:
    with contextlib.suppress(Exception):  # no browser here: the URL was printed
        webbrowser.open(url)


def register(sub: Any) -> None:
    p = sub.add_parser("up", help="start the API, a worker and the watchdog (embedded default)")
    p.add_argument("--host", help="bind address (default $GAITLAB_HOST or 127.0.0.1)")
    p.add_argument("--port", type=positive_int, help="port (default $GAITLAB_PORT or 8000)")
    p.add_argument("--workers", type=positive_int, help="worker processes (default: all cores)")
    p.add_argument("--no-browser", action="store_true", help="do not open the dashboard")
    p.set_defaults(func=cmd_up)

    p = sub.add_parser("api", help="serve the API and dashboard only")
    p.add_argument("--host", help="bind address (default $GAITLAB_HOST or 127.0.0.1)")
    p.add_argument("--port", type=positive_int, help="port (default $GAITLAB_PORT or 8000)")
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
