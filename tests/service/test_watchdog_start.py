"""The worker starts its watchdog: the preparation it does first, in the main thread, must run
(a name it uses that no longer exists kept the watchdog from ever starting, and with it the
re-dispatch of a dead worker's work)."""

from __future__ import annotations

from pathlib import Path

from backend.db import upgrade
from backend.settings import Settings


def test_the_watchdog_is_prepared_and_started(tmp_path: Path) -> None:
    from worker import celery_app, runner

    url = f"sqlite:///{tmp_path / 'w.sqlite'}"
    upgrade(url)
    runner._state.clear()
    runner._state["settings"] = Settings(
        _env_file=None,
        var_dir=tmp_path / "var",
        database_url=url,
        broker_url="filesystem://",
        watchdog_interval_s=3600,
    )
    try:
        celery_app._prepare_for_threads()  # raises if it reaches for what is not there
        assert runner._state.get("db") is not None  # the engines were made in this thread
        before = len(celery_app._watchdogs)
        celery_app._start_watchdog()
        assert len(celery_app._watchdogs) == before + 1
        assert celery_app._watchdogs[-1]._thread.is_alive()
    finally:
        celery_app._stop_watchdog()
        celery_app._watchdogs.clear()
        if "db" in runner._state:
            runner._state["db"].dispose()
        runner._state.clear()
