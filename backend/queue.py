"""Sending work to the workers by task name (backend.tasknames); the API imports no worker
code, only the Celery configuration (backend.broker). A message that cannot be sent is not
fatal: the watchdog re-drives the run."""

from __future__ import annotations

import logging
from typing import Any

from backend.settings import Settings

log = logging.getLogger(__name__)


class TaskQueue:
    def __init__(self, settings: Settings):
        self.settings = settings
        self._celery: Any = None

    @property
    def celery(self) -> Any:
        if self._celery is None:
            from backend.broker import make_celery

            self._celery = make_celery(self.settings)
        return self._celery

    def send(self, name: str, *args: Any) -> bool:
        try:
            self.celery.send_task(name, args=list(args))
        except Exception as exc:
            log.warning("could not enqueue %s%r: %s", name, args, exc)
            return False
        return True
