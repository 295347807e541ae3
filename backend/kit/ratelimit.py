"""A sliding-window rate limit per key (an API token): at most `limit` hits in any `window_s`.

`RedisLimiter` keeps each key's window in a Redis sorted set, updated by one Lua script, so
that every API process shares it; `MemoryLimiter` keeps it in the process (the embedded
default runs one API process). A Redis that does not answer does not block run creation:
the limiter falls back to the in-process window until Redis answers again.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections import deque
from typing import Protocol

log = logging.getLogger(__name__)


class Limiter(Protocol):
    def hit(self, key: str) -> float | None:
        """Count a hit for `key`: None when allowed, else the seconds until one would be."""
        ...


class NoLimit:
    def hit(self, key: str) -> float | None:
        return None


class MemoryLimiter:
    def __init__(self, limit: int, window_s: float, clock=time.monotonic):  # type: ignore[no-untyped-def]
        self.limit = limit
        self.window_s = window_s
        self.clock = clock
        self._hits: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def hit(self, key: str) -> float | None:
        now = self.clock()
        with self._lock:
            hits = self._hits.setdefault(key, deque())
            while hits and hits[0] <= now - self.window_s:
                hits.popleft()
            if len(hits) >= self.limit:
                return hits[0] + self.window_s - now
            hits.append(now)
            if len(self._hits) > 10_000:  # forget idle keys
                for stale in [
                    k for k, v in self._hits.items() if not v or v[-1] <= now - self.window_s
                ]:
                    del self._hits[stale]
            return None


# KEYS[1] the window; ARGV: now (ms), window (ms), limit, a unique member.
# Returns 0 when the hit is counted, else the milliseconds until the oldest hit leaves.
_SCRIPT = """
local key = KEYS[1]
local now = tonumber(ARGV[1])
local window = tonumber(ARGV[2])
local limit = tonumber(ARGV[3])
redis.call('ZREMRANGEBYSCORE', key, '-inf', now - window)
if redis.call('ZCARD', key) >= limit then
  local oldest = redis.call('ZRANGE', key, 0, 0, 'WITHSCORES')
  return math.max(1, tonumber(oldest[2]) + window - now)
end
redis.call('ZADD', key, now, ARGV[4])
redis.call('PEXPIRE', key, window)
return 0
"""


class RedisLimiter:
    def __init__(self, url: str, limit: int, window_s: float, prefix: str = "gaitlab:rate:"):
        import redis

        self.client = redis.Redis.from_url(url, socket_timeout=2, socket_connect_timeout=2)
        self.script = self.client.register_script(_SCRIPT)
        self.limit = limit
        self.window_s = window_s
        self.prefix = prefix
        self.fallback = MemoryLimiter(limit, window_s)

    def hit(self, key: str) -> float | None:
        now_ms = int(time.time() * 1000)
        try:
            wait_ms = self.script(
                keys=[self.prefix + key],
                args=[
                    now_ms,
                    int(self.window_s * 1000),
                    self.limit,
                    f"{now_ms}-{uuid.uuid4().hex}",
                ],
            )
        except Exception as exc:
            log.warning("rate limit: Redis does not answer (%s); limiting in this process", exc)
            return self.fallback.hit(key)
        return None if not wait_ms else int(wait_ms) / 1000.0


def limiter_for(limit: tuple[int, float] | None, redis_url: str | None) -> Limiter:
    if limit is None:
        return NoLimit()
    if redis_url:
        return RedisLimiter(redis_url, *limit)
    return MemoryLimiter(*limit)


def retry_after(wait_s: float) -> str:
    return str(max(1, math.ceil(wait_s)))
