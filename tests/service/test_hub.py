"""The SSE fan-out hub: one reader per run hands every event, once and in order, to every
watcher; a slow watcher delays nobody else; replays from before the window come from the store."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
from typing import Any

import pytest

from backend.events.bus import Listener
from backend.events.hub import PING, Hub, StreamEvent, _encode, database_fetch
from backend.models import Run
from backend.runs.state import Action, transition

from .conftest import SMALL_RUN
from .factories import grow_history


def run_async(coro: Any) -> Any:
    """asyncio.run in a thread of its own: where the browser tests ran first, Playwright's sync
    API keeps an event loop running in the main thread, and asyncio.run refuses to nest."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


class Store:
    """A stand-in for the events table: the same fetch contract, counting its reads."""

    def __init__(self, run_id: int = 1):
        self.run_id = run_id
        self.events: list[StreamEvent] = []
        self.state: str | None = "RUNNING"
        self.reads = 0

    def append(self, kind: str, payload: dict[str, Any]) -> None:
        self.events.append(_encode(len(self.events) + 1, kind, payload))

    def finish(self, state: str = "COMPLETED") -> None:
        self.append("state", {"state": state})
        self.state = state

    def fetch(
        self, run_id: int, after: int | None, limit: int
    ) -> tuple[list[StreamEvent], str | None]:
        self.reads += 1
        if run_id != self.run_id or self.state is None:
            return [], None
        if after is None:
            after = max(0, len(self.events) - limit)
        return [e for e in self.events if e.seq > after][:limit], self.state


def make_hub(store: Store, window: int = 256, ping_s: float = 5.0) -> tuple[Hub, Listener]:
    listener = Listener(None, poll_interval_s=0.01)
    hub = Hub(store.fetch, listener, poll_interval_s=0.01, ping_interval_s=ping_s, window=window)
    return hub, listener


async def collect(hub: Hub, run_id: int, after: int = 0) -> list[int]:
    return [e.seq async for e in hub.watch(run_id, after) if e is not PING]


def test_many_watchers_get_every_event_once_in_order_from_one_reader() -> None:
    store = Store()

    async def main() -> list[list[int]]:
        hub, listener = make_hub(store)
        watchers = [asyncio.create_task(collect(hub, 1)) for _ in range(200)]
        for g in range(30):
            await asyncio.sleep(0.005)
            store.append("generation", {"generation": {"index": g}})
            listener.wake(1)
        store.finish()
        listener.wake(1)
        results = await asyncio.wait_for(asyncio.gather(*watchers), 30)
        assert hub.feeds == {}  # the last watcher leaving drops the feed and its reader
        return results

    results = run_async(main())
    expected = list(range(1, 32))
    assert all(seqs == expected for seqs in results)
    # one reader for the run, not one per watcher: far fewer reads than 200 watchers x events
    assert store.reads < 200


def test_a_slow_watcher_does_not_hold_back_the_others() -> None:
    store = Store()

    async def main() -> tuple[list[int], list[list[int]]]:
        hub, listener = make_hub(store, window=4)  # a small window: the slow one falls out
        stuck = asyncio.Event()
        slow_seen: list[int] = []

        async def slow() -> None:
            async for event in hub.watch(1, 0):
                if event is PING:
                    continue
                slow_seen.append(event.seq)
                if event.seq == 1:
                    await stuck.wait()  # a client that stopped reading

        slow_task = asyncio.create_task(slow())
        fast = [asyncio.create_task(collect(hub, 1)) for _ in range(20)]
        for g in range(20):
            await asyncio.sleep(0.005)
            store.append("generation", {"generation": {"index": g}})
            listener.wake(1)
        store.finish()
        listener.wake(1)
        fast_results = await asyncio.wait_for(asyncio.gather(*fast), 30)  # the slow one waits
        assert slow_seen == [1] and not slow_task.done()
        stuck.set()
        await asyncio.wait_for(slow_task, 30)
        return slow_seen, fast_results

    slow_seen, fast_results = run_async(main())
    expected = list(range(1, 22))
    assert all(seqs == expected for seqs in fast_results)
    assert slow_seen == expected  # caught up from the store, nothing lost or repeated


def test_resuming_after_an_event_id_replays_the_rest_even_before_the_window() -> None:
    store = Store()
    for g in range(50):
        store.append("generation", {"generation": {"index": g}})
    store.finish()

    async def main() -> list[list[int]]:
        hub, _ = make_hub(store, window=8)
        return await asyncio.gather(collect(hub, 1, 3), collect(hub, 1, 45), collect(hub, 1, 51))

    from_3, from_45, from_end = run_async(main())
    assert from_3 == list(range(4, 52))
    assert from_45 == list(range(46, 52))
    assert from_end == []  # terminal and nothing new: the stream ends at once


def test_idle_streams_get_keep_alives_and_a_vanished_run_ends_them() -> None:
    store = Store()
    store.append("state", {"state": "RUNNING"})

    async def main() -> list[StreamEvent | None]:
        hub, listener = make_hub(store, ping_s=0.05)
        seen: list[StreamEvent | None] = []
        async for event in hub.watch(1, 0):
            seen.append(event)
            if sum(e is PING for e in seen) == 3:
                store.state = None  # the run was deleted
                listener.wake(1)
        return seen

    seen = run_async(asyncio.wait_for(main(), 30))
    assert seen[0] is not None and seen[0].seq == 1
    assert seen[1:4] == [PING, PING, PING]
    assert json.loads(seen[0].data) == {"state": "RUNNING"}


def test_watchers_of_a_real_database_get_every_event_in_order(db, users) -> None:  # type: ignore[no-untyped-def]
    """A small load scenario: 50 watchers of two runs while a writer tells generations."""
    from backend.auth.service import authenticate
    from backend.runs.schemas import RunCreate
    from backend.runs.service import RunService

    class NoQueue:
        def send(self, *_args: object) -> bool:
            return True

    with db.read() as session:
        ana = authenticate(session, users.ana_token).user  # type: ignore[union-attr]
    service = RunService(db, NoQueue())  # type: ignore[arg-type]
    run_ids = [service.create(ana, RunCreate(**SMALL_RUN)).id for _ in range(2)]

    def produce(run_id: int) -> None:
        grow_history(db, run_id, 6, seed=run_id)
        with db.write() as session:
            run = session.get(Run, run_id)
            transition(session, run, Action.CANCEL)
            transition(session, run, Action.FINISH_CANCEL)

    async def main() -> dict[int, list[list[int]]]:
        listener = Listener(None, poll_interval_s=0.02)
        hub = Hub(database_fetch(db), listener, poll_interval_s=0.02, ping_interval_s=1.0)
        watchers = {
            rid: [asyncio.create_task(collect(hub, rid)) for _ in range(25)] for rid in run_ids
        }
        await asyncio.sleep(0.1)
        await asyncio.gather(*(asyncio.to_thread(produce, rid) for rid in run_ids))
        return {
            rid: await asyncio.wait_for(asyncio.gather(*tasks), 60)
            for rid, tasks in watchers.items()
        }

    results = run_async(main())
    for rid, seen in results.items():
        with db.read() as session:
            last = session.get(Run, rid).event_seq
        assert last == 9  # RUNNING, six generations, CANCELLING, CANCELLED
        assert all(seqs == list(range(1, last + 1)) for seqs in seen)


def test_closing_the_hub_ends_every_stream_with_what_was_stored() -> None:
    """A shutting-down server ends its streams (a graceful shutdown waits for them) after each
    has delivered every stored event; a client resuming from its last id misses nothing."""
    store = Store()
    for g in range(5):
        store.append("generation", {"generation": {"index": g}})

    async def main() -> tuple[list[list[int]], list[int]]:
        hub, _ = make_hub(store, ping_s=30.0)
        watchers = [asyncio.create_task(collect(hub, 1)) for _ in range(20)]
        await asyncio.sleep(0.1)
        hub.close()
        ended = await asyncio.wait_for(asyncio.gather(*watchers), 5)
        store.append("generation", {"generation": {"index": 5}})
        store.finish()
        resumed = await asyncio.wait_for(collect(make_hub(store)[0], 1, after=ended[0][-1]), 5)
        return ended, resumed

    ended, resumed = run_async(main())
    assert all(seqs == [1, 2, 3, 4, 5] for seqs in ended)
    assert resumed == [6, 7]


@pytest.mark.redis
def test_wake_ups_stay_within_their_redis_database_and_deployment() -> None:
    """Redis pub/sub channels ignore database numbers: two deployments on one Redis server (other
    databases, or the same one under another GAITLAB_DEPLOYMENT) do not wake each other's
    streams."""
    import redis

    from backend.events.bus import Listener, Publisher
    from backend.settings import Settings

    base = "redis://127.0.0.1:6379/"
    try:
        redis.Redis.from_url(base + "15").ping()
    except redis.RedisError:
        pytest.skip("Redis is not running on 127.0.0.1:6379")

    def settings(db: int, deployment: str = "gaitlab") -> Settings:
        return Settings(_env_file=None, redis_url=f"{base}{db}", deployment=deployment)

    async def woken(listener_settings: Settings, publisher_settings: Settings) -> bool:
        listener = Listener.for_settings(listener_settings)
        await listener.start()
        try:
            await asyncio.sleep(0.5)  # subscribed
            waiting = asyncio.ensure_future(listener.wait(7, timeout_s=3.0))
            await asyncio.sleep(0.2)
            started = asyncio.get_running_loop().time()
            await asyncio.to_thread(Publisher.for_settings(publisher_settings).publish, [7])
            await waiting
            return asyncio.get_running_loop().time() - started < 2.0
        finally:
            await listener.stop()

    assert run_async(woken(settings(15), settings(15)))  # the probe sees a wake-up
    assert not run_async(woken(settings(15), settings(14)))
    assert not run_async(woken(settings(15), settings(15, "other")))
