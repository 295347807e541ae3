"""One reader per run, many watchers: the per-process fan-out behind the SSE streams.

Each API process keeps one `Feed` per run that someone is watching. The feed's reader task is
the only thing that reads the run's new events from the database (when the listener wakes it,
or at the poll interval); it keeps the most recent ones, already JSON-encoded, in a bounded
window and wakes every watcher. Each watcher keeps its own cursor into that window, so a slow
watcher (a slow client, a full socket) delays nobody but itself. A watcher that is behind the
window (a Last-Event-ID replay from long ago, or one so slow the window moved past it) reads
the missing stretch from the database itself, in pages, and then rejoins the window.

Delivery is gap-free and in order because sequence numbers are: a run's events commit in `seq`
order (`append_event` row-locks the run on PostgreSQL; SQLite serializes writers), so reading
`seq > cursor` never skips an event that commits later. Every watcher yields exactly the
events after its cursor, once, and stops after a terminal state event (or when the run is
gone, or terminal with nothing left to deliver).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any, Protocol

from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

from backend.db import Database
from backend.events.bus import cancel
from backend.events.store import events_after
from backend.models import Run
from catalogue.runs import TERMINAL_STATES

log = logging.getLogger(__name__)

PAGE = 500  # events per database read


@dataclass(frozen=True, slots=True)
class StreamEvent:
    seq: int
    kind: str
    data: str  # the payload, JSON-encoded once for every watcher
    terminal: bool


# (run id, `after` or None for the run's last `limit` events, limit) -> (the events, in seq
# order, at most `limit`; the run's state read before them, None when the run is gone)
Fetch = Callable[[int, int | None, int], tuple[list[StreamEvent], str | None]]


class Waker(Protocol):
    async def wait(self, run_id: int, timeout_s: float | None = None) -> None: ...


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _encode(seq: int, kind: str, payload: dict[str, Any]) -> StreamEvent:
    try:
        data = json.dumps(payload, allow_nan=False, default=str)
    except ValueError:  # NaN or infinity: null, as JSON has neither
        data = json.dumps(_finite(payload), default=str)
    terminal = kind == "state" and payload.get("state") in TERMINAL_STATES
    return StreamEvent(seq, kind, data, terminal)


def database_fetch(db: Database) -> Fetch:
    def fetch(run_id: int, after: int | None, limit: int) -> tuple[list[StreamEvent], str | None]:
        with db.read() as session:
            # the state first: a terminal state read here has its event in the rows below
            head = session.execute(
                select(Run.state, Run.event_seq).where(Run.id == run_id)
            ).one_or_none()
            if head is None:
                return [], None
            state, last = head
            if after is None:
                after = max(0, int(last) - limit)
            rows = [
                _encode(e.seq, e.kind, e.payload)
                for e in events_after(session, run_id, after, limit)
            ]
            return rows, state

    return fetch


class Feed:
    """The events of one run that this process's watchers are following."""

    def __init__(self, hub: Hub, run_id: int):
        self.hub = hub
        self.run_id = run_id
        self.window: deque[StreamEvent] = deque(maxlen=hub.window)
        self.last_seq = 0  # the highest seq read
        self.state: str | None = None  # as read with the last page
        self.ready = asyncio.Event()  # the first read is done
        self.final = False  # gone or terminal, and every event of it read: nothing will follow
        self.watchers = 0
        self.reads = 0
        self._changed = asyncio.Event()
        self._task: asyncio.Task[None] | None = None

    # ------------------------------------------------------------------ the reader
    def start(self) -> None:
        self._task = asyncio.create_task(self._read_forever(), name=f"feed-{self.run_id}")

    async def stop(self) -> None:
        await cancel(self._task)
        self._task = None

    def _publish(self) -> None:
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    async def _read_forever(self) -> None:
        hub = self.hub
        first = True
        while True:
            try:
                # first the recent tail only: older events are read by the watchers needing them
                after, limit = (None, hub.window) if first else (self.last_seq, PAGE)
                rows, state = await hub.read(self.run_id, after, limit)
                first = False
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # keep the watchers; try again at the poll interval
                log.warning("reading the events of run %s failed: %s", self.run_id, exc)
                await asyncio.sleep(hub.poll_interval_s)
                continue
            self.reads += 1
            fresh = [e for e in rows if e.seq > self.last_seq]
            if fresh:
                self.window.extend(fresh)
                self.last_seq = fresh[-1].seq
            self.state = state
            more = len(rows) >= limit  # a full page: more are waiting
            if (state is None or state in TERMINAL_STATES) and not more:
                self.final = True
            if fresh or self.final or not self.ready.is_set():
                self.ready.set()
                self._publish()
            if self.final:
                return
            if more:
                continue
            await hub.waker.wait(self.run_id, hub.poll_interval_s)

    # ------------------------------------------------------------------ the watchers
    async def changed(self, timeout_s: float) -> bool:
        """Wait until the feed read something new (True) or `timeout_s` passed (False)."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._changed.wait(), timeout_s)
            return True
        return False

    def after(self, cursor: int) -> list[StreamEvent] | None:
        """The window's events after `cursor`, or None when the window starts past it."""
        if not self.window or self.window[-1].seq <= cursor:
            return []
        if self.window[0].seq > cursor + 1:
            return None
        return [e for e in self.window if e.seq > cursor]


PING = None  # what `Hub.watch` yields when it is time for a keep-alive


class Hub:
    """The feeds of one API process, created on a run's first watcher, dropped on its last."""

    def __init__(
        self,
        fetch: Fetch,
        waker: Waker,
        *,
        poll_interval_s: float,
        ping_interval_s: float,
        window: int = 256,
    ):
        self.fetch = fetch
        self.waker = waker
        self.poll_interval_s = poll_interval_s
        self.ping_interval_s = ping_interval_s
        self.window = max(1, window)
        self.feeds: dict[int, Feed] = {}
        self.closing = False

    def close(self) -> None:
        """The server is shutting down: every watcher delivers what its feed holds and ends,
        and new ones end once caught up (clients reconnect with Last-Event-ID, to this server
        or another); a graceful shutdown waits for open responses, and a stream stays open
        for as long as its run goes on."""
        self.closing = True
        for feed in list(self.feeds.values()):
            feed.ready.set()
            feed._publish()

    async def read(
        self, run_id: int, after: int | None, limit: int
    ) -> tuple[list[StreamEvent], str | None]:
        return await run_in_threadpool(self.fetch, run_id, after, limit)

    async def stop(self) -> None:
        for feed in list(self.feeds.values()):
            await feed.stop()
        self.feeds.clear()

    def _join(self, run_id: int) -> Feed:
        feed = self.feeds.get(run_id)
        if feed is None:
            feed = self.feeds[run_id] = Feed(self, run_id)
            feed.start()
        feed.watchers += 1
        return feed

    async def _leave(self, feed: Feed) -> None:
        feed.watchers -= 1
        if feed.watchers == 0 and self.feeds.get(feed.run_id) is feed:
            del self.feeds[feed.run_id]
            await feed.stop()

    async def watch(self, run_id: int, after: int) -> AsyncIterator[StreamEvent | None]:
        """Every event of the run after `after`, in order and once; None now and then for a
        keep-alive. Ends after a terminal state event, or when nothing more will come."""
        feed = self._join(run_id)
        cursor = after
        try:
            while not feed.ready.is_set():
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(feed.ready.wait(), self.ping_interval_s)
                if not feed.ready.is_set():
                    yield PING
            while True:
                batch = feed.after(cursor)
                if batch is None:
                    # behind the window: this watcher reads the stretch it missed itself
                    batch, state = await self.read(run_id, cursor, PAGE)
                    if not batch and state is None:
                        return  # the run is gone
                if batch:
                    for event in batch:
                        if event.seq <= cursor:
                            continue
                        cursor = event.seq
                        yield event
                        if event.terminal:
                            return
                    continue
                if feed.final or self.closing:
                    return  # terminal (or gone) and everything delivered, or shutting down
                if not await feed.changed(self.ping_interval_s):
                    yield PING
        finally:
            await self._leave(feed)
