"""The Celery configuration, shared by the API (which only sends tasks, by the names in
backend.tasknames) and the workers (worker.celery_app adds the tasks and the worker's signals).
It imports no worker code.

Reliability settings: late acks with prefetch 1 (a message is acknowledged only after its task
finished, and a worker holds one message at a time), requeue when a pool process dies, a hard
time limit per task, and worker processes recycled after a number of tasks. No result backend
is needed by the run pipeline (its results go to the database); the stateless `evaluate_batch`
task uses one when `GAITLAB_RESULT_BACKEND` is set.
"""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Sequence
from queue import Empty
from typing import Any

from celery import Celery
from kombu.exceptions import ChannelError
from kombu.transport import filesystem
from kombu.utils.json import dumps

from backend.settings import Settings, get_settings

_stamp_lock = threading.Lock()
_last_stamp = 0


def _message_stamp() -> str:
    """A message file's sort key: consumers take the files in name order, so the names must
    sort as the messages were sent. The wall clock in nanoseconds, zero-padded to a fixed
    width (kombu's own names use unpadded milliseconds since boot: two messages sent in one
    millisecond come out in random order, and at 10^k ms every newer one sorts before the
    older), strictly increasing within a process; a queue folder outlives a reboot, so the
    clock is the wall clock, not the boot-relative one."""
    global _last_stamp
    with _stamp_lock:
        _last_stamp = max(time.time_ns(), _last_stamp + 1)
        return f"{_last_stamp:020d}"


class _AtomicFilesystemChannel(filesystem.Channel):
    """kombu's filesystem channel, writing each message atomically.

    kombu creates the message file and then writes it, so a consumer can take (rename) and
    read the file before its content is there, and a producer killed mid-write leaves a
    truncated message; either crashes the consuming worker. Here the message is written under
    a name no consumer matches, then renamed into place in one step.
    """

    def _put(self, queue: str, payload: object, **kwargs: object) -> None:  # type: ignore[override]
        name = f"{_message_stamp()}_{uuid.uuid4()}.{queue}.msg"
        final = os.path.join(self.data_folder_out, name)
        partial = os.path.join(self.data_folder_out, f".{name}.part")
        try:
            with open(partial, "wb") as fh:
                fh.write(dumps(payload).encode())
            os.replace(partial, final)
        except OSError as exc:
            raise ChannelError(f"cannot add message {name!r} to the queue folder") from exc

    def basic_ack(self, delivery_tag: Any, multiple: bool = False) -> None:
        super().basic_ack(delivery_tag, multiple)
        self.connection.wake()

    def basic_reject(self, delivery_tag: Any, requeue: bool = False) -> None:
        super().basic_reject(delivery_tag, requeue)
        self.connection.wake()


# the consumer polls this often for a while after it last took or finished a message, then
# backs off (doubling) to the configured `polling_interval`
ACTIVE_WINDOW_S = 2.0


class FilesystemTransport(filesystem.Transport):
    """kombu's filesystem transport, polling adaptively and woken by its own acks.

    kombu's consumer polls the queue folder every `polling_interval` (sleeping in between),
    so every hand-off (a message sent by another process, a pool slot freed by an ack) waits
    half that interval on average, and a generation makes several. Here the consumer polls
    every `active_polling_interval` while messages come and go, backs off to
    `polling_interval` when idle, and an ack or reject of this connection (a pool slot
    freed, so that one more message may be taken) wakes it at once.
    """

    Channel = _AtomicFilesystemChannel

    def __init__(self, client: Any, **kwargs: Any) -> None:
        super().__init__(client, **kwargs)
        options = client.transport_options
        self.active_polling_interval = float(
            options.get("active_polling_interval", self.polling_interval)
        )
        self._woken = threading.Event()
        self._active_at = time.monotonic()

    def wake(self) -> None:
        self._active_at = time.monotonic()
        self._woken.set()

    def drain_events(  # type: ignore[override]
        self, connection: Any, timeout: float | None = None
    ) -> None:
        started = time.monotonic()
        interval = self.active_polling_interval
        while True:
            self._woken.clear()
            try:
                self.cycle.get(self._deliver, timeout=timeout)  # type: ignore[attr-defined]
            except Empty:
                now = time.monotonic()
                if timeout is not None and now - started >= timeout:
                    raise TimeoutError() from None
                if now - self._active_at < ACTIVE_WINDOW_S:
                    interval = self.active_polling_interval
                else:
                    backed_off = min(2 * interval, self.polling_interval)
                    interval = max(self.active_polling_interval, backed_off)
                wait = interval
                if timeout is not None:
                    wait = min(wait, max(0.0, timeout - (now - started)))
                self._woken.wait(wait)
            else:
                self._active_at = time.monotonic()
                return


def _broker_options(settings: Settings) -> dict[str, object]:
    url = str(settings.broker_url)
    if url.startswith("filesystem"):
        root = settings.broker_folder
        for sub in ("queue", "processed", "control"):
            (root / sub).mkdir(parents=True, exist_ok=True)
        return {
            "data_folder_in": str(root / "queue"),
            "data_folder_out": str(root / "queue"),
            "processed_folder": str(root / "processed"),
            "control_folder": str(root / "control"),
            "store_processed": False,
            "polling_interval": settings.broker_polling_interval_s,
            "active_polling_interval": settings.broker_active_polling_interval_s,
        }
    if url.startswith(("redis://", "rediss://")):
        return {"visibility_timeout": settings.visibility_timeout_s}
    return {}


def make_celery(settings: Settings | None = None, include: Sequence[str] = ()) -> Celery:
    """A Celery app for `settings`; `include`: the task modules a worker imports at start."""
    settings = settings or get_settings()
    app = Celery("gaitlab", broker=settings.broker_url, include=list(include))
    app.conf.update(
        broker_transport_options=_broker_options(settings),
        broker_transport=(
            "backend.broker:FilesystemTransport"
            if str(settings.broker_url).startswith("filesystem")
            else None
        ),
        broker_connection_retry_on_startup=True,
        result_backend=settings.result_backend,
        task_ignore_result=True,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_time_limit=settings.task_time_limit_s,
        task_soft_time_limit=max(1, settings.task_time_limit_s - 10),
        worker_max_tasks_per_child=settings.worker_max_tasks_per_child,
        task_serializer="json",
        accept_content=["json"],
        result_serializer="json",
        task_default_queue=settings.queue,
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
    )
    app.conf.gaitlab_settings = settings
    return app
