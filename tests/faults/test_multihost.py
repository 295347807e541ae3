"""A worker on another host: everything it needs travels through the broker and the database.

The test makes that other host itself: a network namespace joined to this machine (the API's
host) by a veth pair, with addresses on that pair only, and runs a real `gaitlab worker` inside
it, under a hostname of its own (a UTS namespace) and with the API's directories and the
servers' directories hidden under empty mounts (a mount namespace), its working directory and
var dir its own. Inside, 127.0.0.1 is the namespace's own loopback, where nothing listens.

PostgreSQL and Redis are private servers of the test listening on the API host's end of the
pair and nowhere else (the machine's own servers listen on 127.0.0.1 only, and are left as
they are); the API (`gaitlab api`, on this host) reaches them at that address too. A short
run submitted to the API completes with every generation persisted once, each candidate
evaluated by the worker in the namespace (its hostname is recorded with each), and the event
stream carries every generation to the API's client.

The test skips where it cannot make a namespace (not root, no `ip` or `unshare`, no
privilege); the namespace and the veth pair are removed whatever happens.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import socket
import subprocess
import sys
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select

from backend.models import Candidate

from .conftest import (
    SMALL,
    PostgresServer,
    RedisServer,
    ServiceProcess,
    Stack,
    private_postgres,
    private_redis,
)

pytest.importorskip("worker.optimize")
pytestmark = [pytest.mark.faults, pytest.mark.slow]

IP = shutil.which("ip")
UNSHARE = shutil.which("unshare")


@dataclass(frozen=True)
class Namespace:
    """A network namespace joined to this host by a veth pair: `host_address` is this host's
    end, `address` the namespace's."""

    name: str
    host_link: str
    link: str
    host_address: str
    address: str

    def exec(self, *argv: str) -> list[str]:
        """`argv` run inside the namespace."""
        return [str(IP), "netns", "exec", self.name, *argv]

    def run(self, *argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            self.exec(*argv), capture_output=True, text=True, timeout=30, check=False
        )


def _ip(*argv: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [str(IP), *argv], capture_output=True, text=True, timeout=30, check=False
    )
    if check and result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(argv)}: {result.stderr.strip()}")
    return result


def _unused_subnet() -> int:
    """A third octet x whose 10.231.x.0/30 no address of this host is in."""
    taken = _ip("-o", "-4", "addr", "show").stdout
    for _ in range(50):
        x = random.randrange(1, 255)
        if f" 10.231.{x}." not in taken:
            return x
    raise RuntimeError("no free 10.231.x.0/30 subnet on this host")


def namespace_unavailable() -> str | None:
    """Why this machine cannot host the test's namespace, or None."""
    if os.geteuid() != 0:
        return "making a network namespace needs root"
    if IP is None or UNSHARE is None:
        return "iproute2's `ip` and util-linux's `unshare` are needed"
    return None


@contextlib.contextmanager
def network_namespace() -> Iterator[Namespace]:
    """A fresh namespace with its veth pair (the namespace's loopback up); every process left in
    it is killed and the namespace and the pair removed on the way out, failure or not."""
    reason = namespace_unavailable()
    if reason:
        pytest.skip(reason)
    tag = uuid.uuid4().hex[:6]
    x = _unused_subnet()
    ns = Namespace(
        name=f"gaitlab-{tag}",
        host_link=f"glh{tag}",
        link=f"gln{tag}",
        host_address=f"10.231.{x}.1",
        address=f"10.231.{x}.2",
    )
    made = _ip("netns", "add", ns.name, check=False)
    if made.returncode != 0:
        pytest.skip(f"cannot make a network namespace here: {made.stderr.strip()}")
    try:
        _ip("link", "add", ns.host_link, "type", "veth", "peer", "name", ns.link)
        _ip("link", "set", ns.link, "netns", ns.name)
        _ip("addr", "add", f"{ns.host_address}/30", "dev", ns.host_link)
        _ip("link", "set", ns.host_link, "up")
        _ip("-n", ns.name, "addr", "add", f"{ns.address}/30", "dev", ns.link)
        _ip("-n", ns.name, "link", "set", ns.link, "up")
        _ip("-n", ns.name, "link", "set", "lo", "up")
        yield ns
    finally:
        for pid in _ip("netns", "pids", ns.name, check=False).stdout.split():
            with contextlib.suppress(ProcessLookupError, ValueError):
                os.kill(int(pid), 9)
        _ip("netns", "del", ns.name, check=False)  # takes its end of the pair, and so both
        _ip("link", "del", ns.host_link, check=False)  # in case the pair outlived it


def exists(ns: Namespace) -> tuple[bool, bool]:
    """Whether the namespace, and this host's end of its pair, are still there."""
    names = _ip("netns", "list").stdout.split()
    return ns.name in names, _ip("link", "show", ns.host_link, check=False).returncode == 0


def reachable(ns: Namespace, targets: list[tuple[str, int]]) -> list[bool]:
    """Whether a TCP connection to each (host, port) opens from inside the namespace."""
    probe = (
        "import json, socket, sys\n"
        "def opens(host, port):\n"
        "    try:\n"
        "        socket.create_connection((host, port), timeout=3).close()\n"
        "    except OSError:\n"
        "        return False\n"
        "    return True\n"
        "print(json.dumps([opens(h, p) for h, p in json.loads(sys.argv[1])]))\n"
    )
    result = ns.run(sys.executable, "-c", probe, json.dumps(targets))
    assert result.returncode == 0, result.stderr
    return [bool(x) for x in json.loads(result.stdout)]


def refused_here(host: str, port: int) -> bool:
    try:
        socket.create_connection((host, port), timeout=3).close()
    except OSError:
        return True
    return False


# a sh script run as the other host's first process: its hostname, the API host's directories
# hidden under empty mounts, then the command (argv: hostname, directories…, --, command…)
OTHER_HOST = (
    'hostname "$1"; shift\n'
    'while [ "$1" != "--" ]; do mount -t tmpfs -o size=1m gaitlab-hidden "$1" || exit 1; shift; done\n'
    'shift; exec "$@"\n'
)


def test_namespace_and_veth_are_removed_when_the_test_fails() -> None:
    made: list[Namespace] = []
    with pytest.raises(RuntimeError, match="a failure inside"), network_namespace() as ns:
        made.append(ns)
        assert exists(ns) == (True, True)
        raise RuntimeError("a failure inside")
    assert made and exists(made[0]) == (False, False)


def test_a_worker_on_another_host_completes_a_run(tmp_path: Path) -> None:
    generations, popsize = 3, 4
    with contextlib.ExitStack() as cleanup:
        ns = cleanup.enter_context(network_namespace())
        if UNSHARE is None or ns.run(UNSHARE, "--uts", "--mount", "true").returncode != 0:
            pytest.skip("cannot make UTS and mount namespaces here")
        redis: RedisServer = cleanup.enter_context(private_redis(ns.host_address))
        postgres: PostgresServer = cleanup.enter_context(private_postgres(ns.host_address))
        # the servers listen on the pair's address only: not on this host's loopback, and the
        # namespace's loopback has nothing (the machine's own servers are not reachable there)
        for port in (redis.port, postgres.port):
            assert refused_here("127.0.0.1", port)
        there = [(ns.host_address, redis.port), (ns.host_address, postgres.port)]
        loopback = [("127.0.0.1", port) for port in (redis.port, postgres.port, 5432, 6379)]
        assert reachable(ns, there + loopback) == [True, True, False, False, False, False]

        api_host = tmp_path / "api-host"
        stack = Stack(api_host, redis, postgres)
        cleanup.callback(stack.close)
        assert ns.host_address in stack.database_url and "127.0.0.1" not in stack.database_url
        api = stack.start_api(wait=False)

        far = tmp_path / "other-host"  # its working directory: nothing of the API host's
        far.mkdir()
        hostname = f"gaitlab-far-{uuid.uuid4().hex[:6]}"
        env = {
            **{k: v for k, v in os.environ.items() if not k.startswith("GAITLAB_")},
            "GAITLAB_VAR_DIR": str(far / "var"),
            "GAITLAB_DATABASE_URL": stack.database_url,
            "GAITLAB_BROKER_URL": redis.url,
            "GAITLAB_QUEUE": stack.queue,
            "GAITLAB_WATCHDOG_INTERVAL_S": "1",
            "GAITLAB_STALE_AFTER_S": "5",
            "GAITLAB_EVAL_CHUNK_SIZE": "1",
            "PYTHONUNBUFFERED": "1",
        }
        hidden = [str(api_host), str(redis.directory), str(postgres.directory)]
        command = [sys.executable, "-m", "backend.cli", "worker", "--concurrency", "2"]
        worker = ServiceProcess(
            "worker on the other host",
            ns.exec(
                str(UNSHARE),
                "--uts",
                "--mount",
                "sh",
                "-c",
                OTHER_HOST,
                "sh",
                hostname,
                *hidden,
                "--",
                *command,
            ),
            tmp_path / "other-host.log",  # written by this process, not by the worker
            ready=lambda process: " ready." in process.output(),
            env=env,
            cwd=far,
        )
        stack.workers.append(worker)  # the only worker on the test's queue
        worker.start()
        api.wait_ready()
        banner = worker.output()
        assert f"@{ns.host_address}:{postgres.port}/" in banner
        assert f"broker redis://{ns.host_address}:{redis.port}/0" in banner
        assert "this machine's disk" not in banner

        client = stack.client()
        run = client.submit(
            {
                **SMALL,
                "generations": generations,
                "warm_start": {"controller": "planar-walk-1.25"},
            }
        )
        stack.wait_finished([run["id"]], timeout_s=120)
        events = list(client.events(run["id"]))  # from the first, to the terminal state
        stack.check_history(run["id"], generations, popsize)
        streamed = [e.data["generation"]["index"] for e in events if e.kind == "generation"]
        assert streamed == list(range(generations))

        with stack.db.read() as session:
            workers = set(
                session.scalars(select(Candidate.worker).where(Candidate.run_id == run["id"]))
            )
        assert workers and {w.split(":")[0] for w in workers} == {hostname}, workers
        assert socket.gethostname() != hostname
        final = client.run(run["id"])
        assert final["has_model"]  # made by the worker (the API has no MuJoCo)
        assert client.recording(run["id"])["generation"] == final["best_generation"]
        # the source gait too, replayed from the run row by the worker
        source = httpx.get(
            f"{stack.api_url}/api/runs/{run['id']}/source/recording",
            headers={"Authorization": f"Bearer {stack.token}"},
            timeout=30,
        )
        assert source.status_code == 200, source.text
        assert source.json()["source"] == {"controller": "planar-walk-1.25"}
        # nothing was written on the other host's disk: no database, no broker folder
        assert not (far / "var").exists()
