"""Wake-ups for event listeners. The database holds the events; this only says "look now".

With Redis configured, a committed transaction that appended events publishes the run ids on
the deployment's channel (named by GAITLAB_DEPLOYMENT and the Redis database number), and each API process runs one subscriber that wakes the SSE streams of those runs.
Without Redis (the embedded default) listeners poll the database; with Redis they still re-read
it at a slower pace, so a lost message only delays an event.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import defaultdict
from collections.abc import Callable, Iterable
from typing import Any

import redis
import redis.asyncio as aioredis

CHANNEL = "gaitlab:0:events"  # the default deployment's on Redis database 0; see channel_for
REVOKED = "revoked"  # the message that announces a revoked credential
log = logging.getLogger(__name__)


def channel_for(redis_url: str | None, deployment: str = "gaitlab") -> str:
    """The wake-up channel of a deployment. Pub/sub channels are shared by every database
    number of a Redis server, so the channel names both the deployment and the database."""
    database = 0
    if redis_url:
        with contextlib.suppress(Exception):
            database = int(redis.connection.parse_url(redis_url).get("db") or 0)
    return f"{deployment}:{database}:events"


class Publisher:
    def __init__(self, redis_url: str | None, channel: str | None = None):
        self.redis_url = redis_url
        self.channel = channel or channel_for(redis_url)
        self._client: redis.Redis | None = None

    @classmethod
    def for_settings(cls, settings: Any) -> Publisher:
        return cls(settings.redis_url, channel_for(settings.redis_url, settings.deployment))

    def publish(self, run_ids: Iterable[int]) -> None:
        if not self.redis_url:
            return
        try:
            if self._client is None:
                self._client = redis.Redis.from_url(self.redis_url, socket_timeout=2)
            for run_id in run_ids:
                self._client.publish(self.channel, str(run_id))
        except redis.RedisError as exc:  # listeners fall back to polling
            log.warning("could not publish event wake-up: %s", exc)
            self._client = None

    def publish_revocation(self) -> None:
        """A credential was revoked: every API process re-checks its open streams now."""
        if not self.redis_url:
            return
        try:
            if self._client is None:
                self._client = redis.Redis.from_url(self.redis_url, socket_timeout=2)
            self._client.publish(self.channel, REVOKED)
        except redis.RedisError as exc:  # the processes' periodic checks still find it
            log.warning("could not publish a revocation: %s", exc)
            self._client = None


async def cancel(task: asyncio.Task[None] | None) -> None:
    """Cancel a background task and wait for it to end, whatever it raises."""
    if task is not None:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task


class Listener:
    """One per API process: maps wake-ups from Redis to the streams waiting on a run."""

    def __init__(
        self,
        redis_url: str | None,
        poll_interval_s: float,
        on_revoked: Callable[[], None] | None = None,
        channel: str | None = None,
    ):
        self.redis_url = redis_url
        self.channel = channel or channel_for(redis_url)
        self.on_revoked = on_revoked
        self.poll_interval_s = poll_interval_s if not redis_url else max(poll_interval_s, 5.0)
        self._waiters: dict[int, set[asyncio.Event]] = defaultdict(set)
        self._task: asyncio.Task[None] | None = None

    @classmethod
    def for_settings(cls, settings: Any, on_revoked: Callable[[], None] | None = None) -> Listener:
        return cls(
            settings.redis_url,
            settings.sse_poll_interval_s,
            on_revoked=on_revoked,
            channel=channel_for(settings.redis_url, settings.deployment),
        )

    async def start(self) -> None:
        if self.redis_url and self._task is None:
            self._task = asyncio.create_task(self._subscribe())

    async def stop(self) -> None:
        await cancel(self._task)
        self._task = None

    async def _subscribe(self) -> None:
        url = self.redis_url
        assert url is not None  # started only with Redis configured
        while True:
            try:
                client = aioredis.Redis.from_url(url)
                async with client.pubsub() as pubsub:
                    await pubsub.subscribe(self.channel)
                    async for message in pubsub.listen():
                        if message.get("type") != "message":
                            continue
                        data = message["data"]
                        if data in (REVOKED, REVOKED.encode()):
                            if self.on_revoked is not None:
                                self.on_revoked()
                            continue
                        with contextlib.suppress(ValueError):
                            self.wake(int(data))
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # keep serving by polling; retry the subscription
                log.warning("event subscription lost: %s", exc)
                await asyncio.sleep(1.0)

    def wake(self, run_id: int) -> None:
        for waiter in self._waiters.get(run_id, ()):
            waiter.set()

    async def wait(self, run_id: int, timeout_s: float | None = None) -> None:
        """Return when the run may have new events (woken, or the poll interval passed)."""
        waiter = asyncio.Event()
        self._waiters[run_id].add(waiter)
        try:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(waiter.wait(), timeout_s or self.poll_interval_s)
        finally:
            self._waiters[run_id].discard(waiter)
            if not self._waiters[run_id]:
                self._waiters.pop(run_id, None)
