"""What every request handler shares: settings, database, task queue, event listener and hub."""

from __future__ import annotations

from dataclasses import dataclass

from backend.db import Database
from backend.events.bus import Listener, Publisher
from backend.events.hub import Hub
from backend.events.revocations import Credentials
from backend.kit.ratelimit import Limiter
from backend.queue import TaskQueue
from backend.settings import Settings


@dataclass
class AppContext:
    settings: Settings
    db: Database
    queue: TaskQueue
    listener: Listener
    hub: Hub
    run_limiter: Limiter  # runs created per user
    token_limiter: Limiter  # API tokens created per user
    credentials: Credentials  # ends the streams whose credential is revoked
    publisher: Publisher

    def revoked(self) -> None:
        """A token or share link was revoked: the open streams re-check their credential now,
        in this process and (through Redis) in every other."""
        self.credentials.announce()
        self.publisher.publish_revocation()
