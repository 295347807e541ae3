"""Rate limits on what users create, built on the `limits` package: a moving window (at most
`limit` hits in any `window_s`), per user.

On the production stack the windows are kept in Redis (`GAITLAB_REDIS_URL`), so that every API
process shares them; embedded, in the process (it runs one API process). A Redis that does not
answer does not block creation: the limit falls back to an in-process window until Redis
answers again.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Protocol

from limits import RateLimitItemPerSecond
from limits.errors import StorageError
from limits.storage import MemoryStorage, storage_from_string
from limits.strategies import MovingWindowRateLimiter

log = logging.getLogger(__name__)


class Limiter(Protocol):
    def hit(self, key: str) -> float | None:
        """Count a hit for `key`: None when allowed, else the seconds until one would be."""
        ...


class NoLimit:
    def hit(self, key: str) -> float | None:
        return None


class RateLimit:
    """`limit` hits per `window_s` and key, in Redis at `redis_url` or in the process."""

    def __init__(
        self,
        limit: tuple[int, float],
        redis_url: str | None,
        namespace: str,
        *,
        prefix: str = "gaitlab",
    ):
        count, window_s = limit
        self.limit, self.window_s = count, window_s
        self.item = RateLimitItemPerSecond(count, max(1, round(window_s)), namespace=namespace)
        self.redis_url = redis_url
        if redis_url:
            storage = storage_from_string(
                redis_url,
                key_prefix=f"{prefix}:rate",
                wrap_exceptions=True,
                socket_timeout=2,
                socket_connect_timeout=2,
            )
        else:
            storage = MemoryStorage()
        self.strategy = MovingWindowRateLimiter(storage)
        self.fallback = MovingWindowRateLimiter(MemoryStorage())

    def _hit(self, strategy: MovingWindowRateLimiter, key: str) -> float | None:
        if strategy.hit(self.item, key):
            return None
        reset = strategy.get_window_stats(self.item, key).reset_time
        return max(0.001, reset - time.time())

    def hit(self, key: str) -> float | None:
        try:
            return self._hit(self.strategy, key)
        except StorageError as exc:
            log.warning("rate limit: Redis does not answer (%s); limiting in this process", exc)
            return self._hit(self.fallback, key)

    def describe(self) -> str:
        return f"at most {self.limit} per {self.window_s:g} s"


def limiter_for(
    limit: tuple[int, float] | None, redis_url: str | None, namespace: str, prefix: str
) -> Limiter:
    if limit is None:
        return NoLimit()
    return RateLimit(limit, redis_url, namespace, prefix=prefix)


def retry_after(wait_s: float) -> str:
    return str(max(1, math.ceil(wait_s)))
