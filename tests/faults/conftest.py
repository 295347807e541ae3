"""Fixtures of the fault suite: private servers that the tests may stop, kill and restart.

Nothing here touches the machine's own PostgreSQL or Redis. A private Redis (no persistence,
so a restart loses every queued message, as a crashed broker would) and a private PostgreSQL
cluster are started once per session on free ports in a temporary directory; each test gets a
fresh database in that cluster, its own Celery queue, and real worker and API subprocesses.

`ServiceProcess` is the one helper every server goes through: a subprocess in its own process
group, with `start`, `stop`, `kill`, `restart` and a readiness probe that `start` waits on.
"""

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
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from backend.auth import service as auth
from backend.cli import worker_command
from backend.client import Client
from backend.db import Database, upgrade
from backend.models import Candidate, Run
from tests.history import assert_complete_history, told

ROOT = Path(__file__).resolve().parents[2]
PG_BIN = Path("/usr/local/bin")
SMALL = {"preset": "planar-walk-1.25", "popsize": 4, "duration": 0.3, "sigma0": 0.3, "seed": 5}


def wait_for(
    predicate: Callable[[], Any], what: str, timeout_s: float = 180.0, interval_s: float = 0.1
) -> Any:
    """Poll `predicate` until it returns something true; fail naming `what` at the deadline."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(interval_s)


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def _probe(check: Callable[[], Any]) -> bool:
    try:
        return bool(check())
    except Exception:
        return False


class ServiceProcess:
    """A server subprocess in its own process group (so signals reach its children too).

    `ready` is a probe (exceptions count as "not yet"); `start` returns once it holds, and fails
    with the tail of the log if the process exits first. `stop` sends `stop_signal` (the
    server's own clean shutdown) and kills the group if that takes longer than `stop_timeout_s`.
    """

    def __init__(
        self,
        name: str,
        argv: Sequence[str],
        log: Path,
        *,
        ready: Callable[[ServiceProcess], bool],
        env: dict[str, str] | None = None,
        cwd: Path = ROOT,
        user: str | None = None,
        stop_signal: int = signal.SIGTERM,
        start_timeout_s: float = 180.0,
        stop_timeout_s: float = 30.0,
    ):
        self.name = name
        self.argv = list(argv)
        self.log = log
        self.ready = ready
        self.env = env
        self.cwd = cwd
        self.user = user
        self.stop_signal = stop_signal
        self.start_timeout_s = start_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.process: subprocess.Popen[bytes] | None = None
        self.log_offset = 0  # where the current process's output starts in `log`
        self.starts = 0

    # ------------------------------------------------------------------ state
    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    @property
    def pid(self) -> int:
        assert self.process is not None, f"{self.name} is not started"
        return self.process.pid

    def output(self) -> str:
        """What the current process wrote so far."""
        if not self.log.exists():
            return ""
        with self.log.open("rb") as fh:
            fh.seek(self.log_offset)
            return fh.read().decode(errors="replace")

    def log_tail(self, chars: int = 3000) -> str:
        return self.log.read_text(errors="replace")[-chars:] if self.log.exists() else ""

    def pids(self) -> set[int]:
        """Every live process of the group (the server and, for a worker, its pool)."""
        if not self.running:
            return set()
        pgid, found = self.pid, set()
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                with contextlib.suppress(OSError, ValueError, IndexError):
                    stat = (entry / "stat").read_text()
                    if int(stat.rsplit(")", 1)[1].split()[2]) == pgid:
                        found.add(int(entry.name))
        return found

    # ------------------------------------------------------------------ life
    def start(self, wait: bool = True) -> ServiceProcess:
        """Start the process and (unless `wait` is false) wait until it is ready."""
        assert not self.running, f"{self.name} is running already"
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with self.log.open("ab") as out:
            self.log_offset = out.tell()
            out.write(f"==== start {self.starts} of {self.name}\n".encode())
            out.flush()
            self.log_offset = out.tell()
            self.process = subprocess.Popen(
                self.argv,
                cwd=self.cwd,
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                user=self.user,
                group=self.user,
                extra_groups=[] if self.user else None,
            )
        self.starts += 1
        if wait:
            self.wait_ready()
        return self

    def wait_ready(self) -> None:
        def ready() -> bool:
            if not self.running:
                raise AssertionError(f"{self.name} exited while starting:\n{self.log_tail()}")
            return _probe(lambda: self.ready(self))

        try:
            wait_for(ready, f"{self.name} to be ready", self.start_timeout_s, 0.1)
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n--- {self.name} log:\n{self.log_tail()}") from None

    def _signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pid, sig)

    def stop(self) -> None:
        """The clean shutdown: `stop_signal`, then SIGKILL if it does not end in time."""
        if not self.running:
            self.process = None
            return
        self._signal(self.stop_signal)
        assert self.process is not None
        try:
            self.process.wait(self.stop_timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"{self.name} did not stop within {self.stop_timeout_s:.0f} s of "
                f"{signal.Signals(self.stop_signal).name}:\n{self.log_tail()}"
            ) from None
        self._reap_group()
        self.process = None

    def kill(self) -> None:
        """kill -9 of the whole process group: no chance to clean up."""
        if self.process is not None:
            self._signal(signal.SIGKILL)
            self.process.wait(30)
            self._reap_group()
        self.process = None

    def _reap_group(self) -> None:
        # a pool child may outlive its parent for a moment; nothing of the group may linger
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)

    def freeze(self) -> None:
        """SIGSTOP the group: the process holds its connections but does nothing."""
        self._signal(signal.SIGSTOP)

    def thaw(self) -> None:
        self._signal(signal.SIGCONT)

    def restart(self, down_s: float = 0.0) -> None:
        self.stop()
        if down_s:
            time.sleep(down_s)  # an outage of this length, not a wait for a condition
        self.start()


# ---------------------------------------------------------------------- Redis
class RedisServer(ServiceProcess):
    """A private Redis listening on `host` only (the loopback unless told otherwise)."""

    def __init__(self, directory: Path, host: str = "127.0.0.1"):
        self.host = host
        self.directory = directory
        self.port = free_port(host)
        self.url = f"redis://{host}:{self.port}/0"
        # no persistence: a restart comes back empty, every queued message lost
        argv = [
            shutil.which("redis-server") or "redis-server",
            "--port",
            str(self.port),
            "--bind",
            host,
            "--save",
            "",
            "--appendonly",
            "no",
            "--dir",
            str(directory),
            "--daemonize",
            "no",
        ]
        if host != "127.0.0.1":  # protected mode answers only loopback clients without a password
            argv += ["--protected-mode", "no"]
        super().__init__("redis", argv, directory / "redis.log", ready=self._ping, cwd=directory)

    def _ping(self, _process: ServiceProcess) -> bool:
        import redis

        return bool(redis.Redis.from_url(self.url, socket_timeout=1).ping())

    def client(self) -> Any:
        import redis

        return redis.Redis.from_url(self.url, socket_timeout=5)


# ---------------------------------------------------------------------- PostgreSQL
class PostgresServer(ServiceProcess):
    """A throwaway cluster, run by the `postgres` user when we are root (it refuses root),
    listening on `host` only (the loopback unless told otherwise; its socket is in
    `directory`)."""

    def __init__(self, directory: Path, user: str | None, host: str = "127.0.0.1"):
        self.host = host
        self.port = free_port(host)
        self.directory = directory
        self.data = directory / "data"
        argv = [
            str(PG_BIN / "postgres"),
            "-D",
            str(self.data),
            "-p",
            str(self.port),
            "-k",
            str(directory),
            "-c",
            f"listen_addresses={host}",
            "-c",
            "fsync=off",
            "-c",
            "synchronous_commit=off",
            "-c",
            "full_page_writes=off",
            "-c",
            "max_connections=300",
        ]
        # SIGINT is PostgreSQL's fast shutdown: clients are disconnected, as in an outage
        super().__init__(
            "postgres",
            argv,
            directory / "postgres.log",
            ready=self._connect,
            cwd=directory,
            user=user,
            stop_signal=signal.SIGINT,
        )

    def initdb(self) -> None:
        subprocess.run(
            [str(PG_BIN / "initdb"), "-D", str(self.data), "-A", "trust", "-U", "postgres"]
            + ["--no-sync", "-E", "UTF8", "--locale", "C"],
            cwd=self.directory,
            user=self.user,
            group=self.user,
            extra_groups=[] if self.user else None,
            check=True,
            capture_output=True,
        )
        if self.host != "127.0.0.1":  # initdb's rules let in only the loopback's clients
            with (self.data / "pg_hba.conf").open("a") as rules:
                rules.write("host all all samenet trust\n")  # the host's directly joined subnets

    def _dsn(self, dbname: str = "postgres") -> str:
        return f"host={self.host} port={self.port} user=postgres dbname={dbname} connect_timeout=3"

    def _connect(self, _process: ServiceProcess) -> bool:
        import psycopg

        with psycopg.connect(self._dsn()) as connection:
            return connection.execute("SELECT 1").fetchone() == (1,)

    def create_database(self) -> str:
        import psycopg

        name = f"gaitlab_faults_{uuid.uuid4().hex[:10]}"
        with psycopg.connect(self._dsn(), autocommit=True) as connection:
            connection.execute(f'CREATE DATABASE "{name}"')
        return f"postgresql+psycopg://postgres@{self.host}:{self.port}/{name}"


def _postgres_user() -> str | None:
    """Who runs the private cluster: ourselves, or `postgres` when we are root."""
    if os.geteuid() != 0:
        return None
    import pwd

    try:
        pwd.getpwnam("postgres")
    except KeyError:
        pytest.skip("running as root and there is no postgres user to run PostgreSQL as")
    return "postgres"


def _start_or_skip(server: ServiceProcess, directory: Path) -> None:
    try:
        server.start()
    except (AssertionError, OSError) as exc:
        server.kill()
        shutil.rmtree(directory, ignore_errors=True)
        pytest.skip(f"the private {server.name} server cannot start: {exc}"[:2000])


@contextlib.contextmanager
def private_redis(host: str = "127.0.0.1") -> Iterator[RedisServer]:
    """A private Redis on `host`, thrown away afterwards (the test skips where none starts)."""
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    directory = Path(tempfile.mkdtemp(prefix="gaitlab-faults-redis-"))
    server = RedisServer(directory, host)
    _start_or_skip(server, directory)
    try:
        yield server
    finally:
        server.kill()
        shutil.rmtree(directory, ignore_errors=True)


@contextlib.contextmanager
def private_postgres(host: str = "127.0.0.1") -> Iterator[PostgresServer]:
    """A private PostgreSQL cluster on `host`, thrown away afterwards (the test skips where
    none starts)."""
    if not all((PG_BIN / tool).exists() for tool in ("initdb", "postgres")):
        pytest.skip(f"PostgreSQL's initdb and postgres are not in {PG_BIN}")
    user = _postgres_user()
    # not under pytest's root-only temporary directory: the postgres user must reach it
    directory = Path(tempfile.mkdtemp(prefix="gaitlab-faults-pg-"))
    directory.chmod(0o755)
    if user is not None:
        shutil.chown(directory, user, user)
    server = PostgresServer(directory, user, host)
    try:
        server.initdb()
    except subprocess.CalledProcessError as exc:
        shutil.rmtree(directory, ignore_errors=True)
        pytest.skip(f"initdb failed: {exc.stderr.decode(errors='replace')[-500:]}")
    _start_or_skip(server, directory)
    try:
        yield server
    finally:
        server.kill()  # the cluster is thrown away: nothing to shut down cleanly
        shutil.rmtree(directory, ignore_errors=True)


@pytest.fixture(scope="session")
def redis_server() -> Iterator[RedisServer]:
    with private_redis() as server:
        yield server


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    with private_postgres() as server:
        yield server


# ---------------------------------------------------------------------- the service
def _worker_ready(process: ServiceProcess) -> bool:
    return " ready." in process.output()


def _api_ready(port: int) -> Callable[[ServiceProcess], bool]:
    def ready(_process: ServiceProcess) -> bool:
        import httpx

        return httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200

    return ready


class Stack:
    """One test's gaitlab: a fresh database on the private cluster, its own queue on the private
    Redis, and worker and API subprocesses started on demand (all stopped by `close`).
    `embedded`: the embedded default instead, a SQLite file and the filesystem broker under the
    test's directory."""

    def __init__(
        self,
        tmp: Path,
        redis: RedisServer,
        postgres: PostgresServer,
        *,
        stale_after_s: float = 5.0,
        env: dict[str, str] | None = None,
        embedded: bool = False,
    ):
        self.tmp = tmp
        self.redis = redis
        self.postgres = postgres
        self.embedded = embedded
        if embedded:
            tmp.mkdir(parents=True, exist_ok=True)
            self.database_url = f"sqlite:///{tmp / 'gaitlab.sqlite'}"
        else:
            self.database_url = postgres.create_database()
        upgrade(self.database_url)
        self.queue = f"faults-{uuid.uuid4().hex[:8]}"
        self.env = {
            **{k: v for k, v in os.environ.items() if not k.startswith("GAITLAB_")},
            "GAITLAB_VAR_DIR": str(tmp / "var"),
            "GAITLAB_DATABASE_URL": self.database_url,
            "GAITLAB_BROKER_URL": "filesystem://" if embedded else redis.url,
            "GAITLAB_QUEUE": self.queue,
            "GAITLAB_WATCHDOG_INTERVAL_S": "1",
            "GAITLAB_MAX_ACTIVE_RUNS": "100",  # the queue scenario submits 20 runs at once
            "GAITLAB_STALE_AFTER_S": str(stale_after_s),
            "GAITLAB_EVAL_CHUNK_SIZE": "1",
            "GAITLAB_SSE_POLL_INTERVAL_S": "0.2",
            "PYTHONUNBUFFERED": "1",
            **(env or {}),
        }
        self.db = Database(self.database_url)
        with self.db.write() as session:
            self.token = str(auth.ensure_admin(session))
        self.workers: list[ServiceProcess] = []
        self.api: ServiceProcess | None = None
        self.api_url = ""
        self._clients: list[Client] = []

    # ------------------------------------------------------------------ processes
    def worker(self, concurrency: int = 1, wait: bool = True) -> ServiceProcess:
        """A new worker process (started): a Celery worker with its pool and its watchdog."""
        number = len(self.workers)
        command = worker_command(
            None, concurrency, "prefork", f"{self.queue}-w{number}@%h", queue=self.queue
        )
        worker = ServiceProcess(
            f"worker {number}",
            command,
            self.tmp / f"worker-{number}.log",
            ready=_worker_ready,
            env=self.env,
        )
        self.workers.append(worker)
        return worker.start(wait)

    def up(self, workers: int, concurrency: int = 1) -> tuple[ServiceProcess, list[ServiceProcess]]:
        """The API and `workers` new workers, started side by side."""
        api = self.start_api(wait=False)
        started = self.start_workers(workers, concurrency)
        api.wait_ready()
        return api, started

    def start_workers(self, count: int, concurrency: int = 1) -> list[ServiceProcess]:
        """`count` new workers, started side by side."""
        started = [self.worker(concurrency, wait=False) for _ in range(count)]
        for worker in started:
            worker.wait_ready()
        return started

    def start_api(self, wait: bool = True) -> ServiceProcess:
        """The API as in production: uvicorn in its own process (`gaitlab api`)."""
        if self.api is None:
            port = free_port()
            self.api_url = f"http://127.0.0.1:{port}"
            self.api = ServiceProcess(
                "api",
                [sys.executable, "-m", "backend.cli", "api", "--port", str(port)],
                self.tmp / "api.log",
                ready=_api_ready(port),
                env=self.env,
            )
        return self.api.start(wait)

    def client(self) -> Client:
        assert self.api is not None, "start the API first"
        client = Client(self.api_url, self.token)
        self._clients.append(client)
        return client

    def close(self) -> None:
        for client in self._clients:
            client.close()
        for process in [*self.workers, *([self.api] if self.api else [])]:
            process.kill()
        self.db.dispose()

    def logs(self) -> str:
        parts = [f"--- {p.name}\n{p.log_tail(4000)}" for p in [*self.workers, self.api] if p]
        return "\n".join(parts)

    def _worker_log_lines(self) -> list[str]:
        lines = "".join(w.log.read_text(errors="replace") for w in self.workers if w.log.exists())
        return lines.splitlines()

    def watchdog_actions(self) -> list[str]:
        """The log lines of every watchdog that re-drove a stale run (all starts of all workers)."""
        return [line for line in self._worker_log_lines() if "watchdog: run" in line]

    def recoveries(self) -> list[str]:
        """The log lines of every worker that re-drove what a gone worker held."""
        return [line for line in self._worker_log_lines() if "watchdog: worker" in line]

    # ------------------------------------------------------------------ the database's view
    def run_row(self, run_id: int) -> Run:
        with self.db.read() as session:
            run = session.get(Run, run_id)
            assert run is not None
            return run

    def told(self, run_id: int) -> list[int]:
        """The generation numbers persisted for the run, with any repeats."""
        return told(self.db, run_id)

    def evaluated(self, run_id: int, generation: int) -> int:
        with self.db.read() as session:
            return int(
                session.scalar(
                    select(func.count(Candidate.cost)).where(
                        Candidate.run_id == run_id, Candidate.generation == generation
                    )
                )
                or 0
            )

    def finished(self, run_ids: Sequence[int]) -> bool:
        with self.db.read() as session:
            states = session.scalars(select(Run.state).where(Run.id.in_(list(run_ids)))).all()
        return len(states) == len(run_ids) and all(
            s in {"COMPLETED", "FAILED", "CANCELLED"} for s in states
        )

    def wait_finished(self, run_ids: Sequence[int], timeout_s: float = 240.0) -> None:
        try:
            wait_for(lambda: self.finished(run_ids), f"runs {list(run_ids)} to finish", timeout_s)
        except AssertionError as exc:
            states = {r: (self.run_row(r).state, self.told(r)) for r in run_ids}
            raise AssertionError(f"{exc}: {states}\n{self.logs()}") from None

    def check_history(self, run_id: int, generations: int, popsize: int) -> None:
        """COMPLETED, generations 0..N-1 each exactly once, every candidate evaluated once."""
        run = self.run_row(run_id)
        assert run.state == "COMPLETED", (run.state, run.error, run.stop_reason)
        assert run.stop_reason == "max_generations"
        assert run.generation == generations
        assert_complete_history(self.db, run_id, generations, popsize)


@pytest.fixture
def make_stack(
    tmp_path: Path, redis_server: RedisServer, postgres_server: PostgresServer
) -> Iterator[Callable[..., Stack]]:
    """`make_stack(stale_after_s=…, env={…})`: the test's stack (one per test)."""
    built: list[Stack] = []

    def make(**options: Any) -> Stack:
        # a test that stopped a server and failed before restarting it leaves it to the next
        for server in (redis_server, postgres_server):
            if not server.running:
                server.start()
        built.append(
            Stack(tmp_path / f"stack-{len(built)}", redis_server, postgres_server, **options)
        )
        return built[-1]

    yield make
    for each in built:
        each.close()


@pytest.fixture
def stack(make_stack: Callable[..., Stack]) -> Stack:
    return make_stack()
