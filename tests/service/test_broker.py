"""The embedded broker (backend/broker.py): kombu's filesystem transport whose consumer is
woken by its own acks."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from kombu import Connection, Consumer, Exchange, Producer, Queue

from backend.broker import FilesystemTransport, _broker_options
from backend.settings import Settings

# polls further apart than any wait below: whatever arrives within one came by a wake-up
SLOW_POLL_S = 60.0


def connection(tmp_path: Path) -> Connection:
    settings = Settings(
        _env_file=None,
        var_dir=tmp_path / "var",
        broker_url="filesystem://",
        broker_polling_interval_s=SLOW_POLL_S,
        broker_active_polling_interval_s=SLOW_POLL_S,
    )
    return Connection(
        "filesystem://",
        transport=FilesystemTransport,
        transport_options=_broker_options(settings),
    )


def test_an_ack_wakes_the_consumer_for_the_next_message(tmp_path: Path) -> None:
    """With one message in hand (prefetch 1) the consumer may take no other; acking it frees
    the slot and wakes the consumer at once instead of at its next poll."""
    queue = Queue("q", Exchange("q"), routing_key="q")
    received: list[Any] = []
    with connection(tmp_path) as producer_connection:
        producer = Producer(producer_connection.channel())
        for n in range(2):
            producer.publish({"n": n}, exchange=queue.exchange, routing_key="q", declare=[queue])
    with connection(tmp_path) as consumer_connection:
        channel = consumer_connection.channel()
        channel.basic_qos(0, 1, False)
        with Consumer(channel, queues=[queue], callbacks=[lambda body, m: received.append(m)]):
            consumer_connection.drain_events(timeout=10)
            assert [m.payload["n"] for m in received] == [0]
            timer = threading.Timer(0.5, received[0].ack)
            timer.start()
            try:
                consumer_connection.drain_events(timeout=SLOW_POLL_S / 2)
            finally:
                timer.cancel()
            assert [m.payload["n"] for m in received] == [0, 1]
            received[1].ack()


def test_messages_are_taken_in_the_order_they_were_sent(tmp_path: Path) -> None:
    """Many messages sent within one millisecond come out first in, first out (the queue
    folder is read in name order, so the names must sort as the messages were sent)."""
    # a name of its own: kombu keeps the bindings it made in a process-wide table, and one
    # already made for another test's folder would not be written to this one
    queue = Queue("fifo", Exchange("fifo"), routing_key="fifo")
    sent = 200
    with connection(tmp_path) as producer_connection:
        producer = Producer(producer_connection.channel())
        for n in range(sent):
            producer.publish({"n": n}, exchange=queue.exchange, routing_key="fifo", declare=[queue])
    taken: list[int] = []
    with connection(tmp_path) as consumer_connection:
        simple = consumer_connection.SimpleQueue(queue)
        for _ in range(sent):
            message = simple.get(timeout=10)
            taken.append(message.payload["n"])
            message.ack()
        simple.close()
    assert taken == list(range(sent))


def test_message_names_sort_by_sending_time_across_a_power_of_ten(monkeypatch: Any) -> None:
    """A stamp keeps its width when the clock gains a digit (unpadded numbers sort 10 before 9)."""
    from backend import broker

    clock = iter([9_999, 10_000, 10_000, 9_000])  # the clock stepping back is never followed
    monkeypatch.setattr(broker.time, "time_ns", lambda: next(clock))
    monkeypatch.setattr(broker, "_last_stamp", 0)
    stamps = [broker._message_stamp() for _ in range(4)]
    assert stamps == sorted(stamps)
    assert len(set(stamps)) == 4 and len(set(map(len, stamps))) == 1
