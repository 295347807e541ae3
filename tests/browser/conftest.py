"""Fixtures of the browser tests: the real stack (API + Celery worker on the embedded default)
and Debian's Chromium driven by Playwright."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator

import pytest

from tests.browser.live import LiveApp, live_app

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/browser/" in item.nodeid.replace("\\", "/"):
            item.add_marker(pytest.mark.browser)


@pytest.fixture(scope="session")
def stack() -> Iterator[LiveApp]:
    with live_app() as app:
        yield app


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    sync_api = pytest.importorskip("playwright.sync_api")
    if not shutil.which(CHROMIUM):
        pytest.skip("Chromium is not installed (make browser)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


class PageProblems:
    """Script errors and Content-Security-Policy violations seen by a page."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def watch(self, page) -> None:  # type: ignore[no-untyped-def]
        page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))

        def on_console(msg) -> None:  # type: ignore[no-untyped-def]
            text = msg.text
            if msg.type == "error" and "Failed to load resource" not in text:
                self.errors.append(f"console error: {text}")
            elif "Content Security Policy" in text:
                self.errors.append(f"CSP: {text}")

        page.on("console", on_console)


def new_page(browser, stack: LiveApp, token: str | None, *, width: int = 1280, height: int = 900):  # type: ignore[no-untyped-def]
    """A fresh context (no stored token, no cookies); with `token`, signed in through ?token=."""
    context = browser.new_context(viewport={"width": width, "height": height}, base_url=stack.url)
    page = context.new_page()
    page.set_default_timeout(30_000)
    problems = PageProblems()
    problems.watch(page)
    page.problems = problems  # type: ignore[attr-defined]
    if token:
        page.goto(f"/?token={token}")
        page.wait_for_selector("#runs-table tbody tr")
    return context, page


@pytest.fixture
def admin_page(browser, stack: LiveApp) -> Iterator[object]:  # type: ignore[no-untyped-def]
    context, page = new_page(browser, stack, stack.admin_token)
    yield page
    problems = page.problems.errors  # type: ignore[attr-defined]
    context.close()
    assert not problems, "\n".join(problems)


# Upper bounds for a tiny run's steps on a busy two-core machine (never expected durations).
SLOW = 420.0

TINY = {"preset": "planar-walk-1.25", "popsize": 4, "duration": 0.5, "seed": 3}


def wait_for(predicate, timeout: float = 120.0, interval: float = 0.25, what: str = "condition"):  # type: ignore[no-untyped-def]
    """Polls `predicate` until it returns something true (and returns that)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(interval)


def run_state(stack: LiveApp, run_id: int) -> str:
    with stack.client() as c:
        return c.get(f"/api/runs/{run_id}").json()["state"]


def create_run(stack: LiveApp, **changes) -> dict:  # type: ignore[no-untyped-def]
    with stack.client() as c:
        res = c.post("/api/runs", json={**TINY, **changes})
        assert res.status_code == 201, res.text
        return res.json()


def live_run(stack: LiveApp, **changes) -> dict:  # type: ignore[no-untyped-def]
    """A tiny run that stays live for the length of any test: its stopping rules are off (a
    run of 0.5 s rollouts stagnates within seconds, and a warm worker tells a generation in
    a fraction of one), and its generations last minutes, not forever, should a test fail
    before it cancels the run."""
    return create_run(
        stack, generations=5000, tolfun=0.0, stagnation_generations=100_000, **changes
    )


def _finished(stack: LiveApp, run: dict) -> dict:
    wait_for(
        lambda: run_state(stack, run["id"]) in {"COMPLETED", "FAILED"},
        SLOW,
        0.5,
        f"run {run['id']} to finish\n{stack.logs()}",
    )
    assert run_state(stack, run["id"]) == "COMPLETED", stack.logs()
    with stack.client() as c:
        wait_for(
            lambda: c.get(f"/api/runs/{run['id']}/recordings/latest").status_code == 200,
            SLOW,
            0.5,
            f"run {run['id']}'s recording",
        )
    return run


@pytest.fixture(scope="session")
def finished_runs(stack: LiveApp) -> tuple[dict, dict]:
    """Two tiny planar runs, submitted together while the queue is empty (three and two
    generations of four 1 s rollouts, seeds 0 and 5), each finished with its recording."""
    first = create_run(stack, generations=3, duration=1.0)
    second = create_run(stack, generations=2, duration=1.0, seed=5)
    return _finished(stack, first), _finished(stack, second)


@pytest.fixture(scope="session")
def finished_run(finished_runs: tuple[dict, dict]) -> dict:
    """A tiny planar run, finished (three generations of four 1 s rollouts)."""
    return finished_runs[0]


@pytest.fixture(scope="session")
def second_finished_run(finished_runs: tuple[dict, dict]) -> dict:
    """Another finished run, for the pages that compare two (two generations, seed 5)."""
    return finished_runs[1]
