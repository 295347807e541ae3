"""`gaitlab up` stops everything it started on SIGINT, SIGTERM and SIGHUP: the API, the Celery
worker and the worker's pool; no process it started is left, in its group or elsewhere."""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (parent pid, process group, state) of every live process."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        out[int(entry)] = (int(fields[1]), int(fields[2]), fields[0])
    return out


def descendants(root: int) -> set[int]:
    table = processes()
    found, frontier = set(), {root}
    while frontier:
        children = {pid for pid, (ppid, _, _) in table.items() if ppid in frontier}
        frontier = children - found
        found |= children
    return found


def alive(pids: set[int]) -> set[int]:
    table = processes()
    return {pid for pid in pids if pid in table and table[pid][2] != "Z"}


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=lambda s: s.name
)
def test_up_leaves_no_process_behind(tmp_path: Path, sig: signal.Signals) -> None:
    port = free_port()
    env = {
        **os.environ,
        "GAITLAB_VAR_DIR": str(tmp_path / "var"),
        "GAITLAB_QUEUE": f"up-{secrets.token_hex(4)}",
        "PYTHONUNBUFFERED": "1",
    }
    for key in ("GAITLAB_DATABASE_URL", "GAITLAB_BROKER_URL", "GAITLAB_ADMIN_TOKEN"):
        env.pop(key, None)
    log = (tmp_path / "up.log").open("wb")
    up = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "up", "--port", str(port), "--workers", "1", "--no-browser"],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 240
        ready = False
        while time.monotonic() < deadline and up.poll() is None:
            seen |= descendants(up.pid)
            try:
                ready = (
                    httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200
                )
            except httpx.HTTPError:
                ready = False
            # the worker and its pool process are up (celery's pool forks after the boot)
            if ready and len(alive(seen)) >= 2 and "ready." in (tmp_path / "up.log").read_text():
                break
            time.sleep(0.3)
        else:
            raise AssertionError("gaitlab up did not start:\n" + (tmp_path / "up.log").read_text())
        seen |= descendants(up.pid)
        assert len(alive(seen)) >= 2, seen  # the worker and at least one pool process
        os.kill(up.pid, sig)
        assert up.wait(timeout=60) == 128 + sig
        deadline = time.monotonic() + 10
        while alive(seen) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not alive(seen), f"left running: {alive(seen)}"
        groups = {up.pid} | {pgid for pid, (_, pgid, _) in processes().items() if pid in seen}
        left = {
            pid for pid, (_, pgid, state) in processes().items() if pgid in groups and state != "Z"
        }
        assert not left, f"left in the process groups: {left}"
        text = (tmp_path / "up.log").read_text()
        token = (tmp_path / "var" / "admin-token").read_text().strip()
        assert f"http://127.0.0.1:{port}/?token={token}" in text
    finally:
        for pid in alive(seen | {up.pid}):
            os.kill(pid, signal.SIGKILL)
        up.wait(timeout=10)
        log.close()
