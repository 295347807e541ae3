"""What a webhook is sent, and when: every notice starts as an event of the run's log.

    run.state_changed   a `state` event of one of the user's runs (every transition)
    run.criteria_met    the run's first generation whose best passes the 20 s criteria: a
                        rollout of at least 20 s without a fall whose speed (over its last
                        half, the last 10 s of a 20 s rollout; bench/gaits.py's window) is
                        within 0.1 m/s of its stage's target, on the run's body (not a
                        planar stage of a 3D run). Judged on the generation's stored best
                        metrics, once per run (a `RunMilestone` row)
    run.stagnated       a generation that is the webhook's `stagnation_generations`-th
                        without an improvement of the run's best (once per plateau)

`on_event` runs inside the transaction that appends the event (backend/events/store.py), so
a notice's deliveries are stored with what they announce or not at all; each has a key (the
event's sequence number, the run's milestone, the plateau's best generation) that makes it
unique per webhook, so that nothing is announced twice. Once the transaction commits, one
delivery task per delivery goes to the workers' queue (a message lost on the way is sent
again by the workers' watchdog, `delivery.overdue`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from typing import Any

from sqlalchemy import event, select
from sqlalchemy.orm import Session

from backend import tasknames
from backend.models import Run, RunMilestone, Webhook, WebhookDelivery, utcnow
from catalogue.stages import run_stages

log = logging.getLogger(__name__)

#: the 20 s criteria of the gait library (bench/gaits.py), as a generation's best is judged
CRITERIA_DURATION_S = 20.0
SPEED_TOLERANCE = 0.1  # m/s
CRITERIA_MET = "criteria_met"

# where a write session collects the deliveries to send once it commits
SEND_KEY = "gaitlab_webhook_deliveries"


def target_speed(run: Run, stage: int) -> float | None:
    """The target speed of the run's `stage` (a stage's own, else the run's), or None for a
    stage on another body than the run's (a planar stage of a 3D run: its walk is not the
    run's)."""
    config = dict(run.config or {})
    stages = run_stages(config)
    own_stage = stages[stage] if 0 <= stage < len(stages) else {}
    if bool(own_stage.get("planar", config.get("planar"))) != bool(config.get("planar")):
        return None
    own = own_stage.get("target_speed")
    value = own if own is not None else config.get("target_speed")
    return float(value) if value is not None else None


def criteria(metrics: dict[str, Any], target: float | None) -> dict[str, Any] | None:
    """The figures of a best that passes the 20 s criteria, or None if it does not."""
    duration = metrics.get("duration_s")
    speed = metrics.get("speed_last_half")
    if speed is None:
        speed = metrics.get("mean_speed")
    if (
        target is None
        or duration is None
        or speed is None
        or metrics.get("fall_time") is not None
        or metrics.get("fell")
        or float(duration) < CRITERIA_DURATION_S - 1e-9
        or abs(float(speed) - target) > SPEED_TOLERANCE
    ):
        return None
    return {
        "duration_s": float(duration),
        "speed": float(speed),
        "target_speed": target,
        "speed_tolerance": SPEED_TOLERANCE,
        "fall_time": None,
    }


def run_summary(run: Run) -> dict[str, Any]:
    return {
        "id": run.id,
        "name": run.name,
        "preset": run.preset,
        "state": run.state,
        "stage": int(run.stage or 0),
        "generation": run.generation,
        "max_generations": run.max_generations,
        "best_cost": run.best_cost,
        "best_generation": run.best_generation,
    }


def _notices(
    session: Session, run: Run, seq: int, kind: str, payload: dict[str, Any]
) -> list[tuple[str, str, dict[str, Any], int | None]]:
    """(event, key, data, stagnation generations or None) of what this run event announces."""
    if kind == "state":
        data = {k: payload.get(k) for k in ("state", "previous", "stop_reason", "error")}
        return [("run.state_changed", f"run:{run.id}:event:{seq}", data, None)]
    if kind != "generation":
        return []
    generation = payload.get("generation") or {}
    index = int(generation.get("index", -1))
    stage = int(generation.get("stage", 0))
    out: list[tuple[str, str, dict[str, Any], int | None]] = []
    figures = criteria(generation.get("best_metrics") or {}, target_speed(run, stage))
    if figures is not None and _first_pass(session, run.id, index):
        data = {
            "generation": index,
            "stage": stage,
            "best_cost": generation.get("best_cost"),
            **figures,
            "best_metrics": generation.get("best_metrics") or {},
        }
        out.append(("run.criteria_met", f"run:{run.id}:{CRITERIA_MET}", data, None))
    if run.best_generation is not None and index > run.best_generation:
        since = index - int(run.best_generation)
        data = {
            "generation": index,
            "stage": stage,
            "best_generation": int(run.best_generation),
            "best_cost": run.best_cost,
            "generations_without_improvement": since,
        }
        key = f"run:{run.id}:stagnated:{run.best_generation}"
        out.append(("run.stagnated", key, data, since))
    return out


def _first_pass(session: Session, run_id: int, generation: int) -> bool:
    """Store the run's criteria milestone at `generation` unless it has one: True if stored."""
    held = session.scalar(
        select(RunMilestone.id).where(
            RunMilestone.run_id == run_id, RunMilestone.kind == CRITERIA_MET
        )
    )
    if held is not None:
        return False
    session.add(RunMilestone(run_id=run_id, kind=CRITERIA_MET, generation=generation))
    return True


def on_event(session: Session, run_id: int, seq: int, kind: str, payload: dict[str, Any]) -> None:
    """Create the deliveries that the run's event `seq` calls for, in the caller's transaction."""
    if kind not in ("state", "generation"):
        return
    run = session.get(Run, run_id)
    if run is None:
        return
    notices = _notices(session, run, seq, kind, payload)
    if not notices:
        return
    hooks = list(session.scalars(select(Webhook).where(Webhook.user_id == run.owner_id)))
    if not hooks:
        return
    rows = session.execute(
        select(WebhookDelivery.webhook_id, WebhookDelivery.key).where(
            WebhookDelivery.webhook_id.in_([h.id for h in hooks]),
            WebhookDelivery.key.in_([key for _, key, _, _ in notices]),
        )
    )
    held = {(int(webhook_id), str(key)) for webhook_id, key in rows}
    now = utcnow()
    created = []
    for hook in hooks:
        for name, key, data, since in notices:
            if name not in hook.events or (hook.id, key) in held:
                continue
            if since is not None and since != hook.stagnation_generations:
                continue
            body = {"webhook_id": hook.id, "run": run_summary(run), "data": data}
            delivery = WebhookDelivery(
                webhook_id=hook.id,
                run_id=run.id,
                event=name,
                key=key,
                payload=body,
                state="pending",
                attempts=0,
                next_attempt_at=now,
                created_at=now,
            )
            session.add(delivery)
            created.append(delivery)
    if created:
        session.flush()
        send_after_commit(session, [d.id for d in created])


# ---------------------------------------------------------------------------- sending
def send_after_commit(session: Session, delivery_ids: Iterable[int]) -> None:
    """Send the delivery tasks of `delivery_ids` once `session` commits (never if it rolls
    back)."""
    session.info.setdefault(SEND_KEY, []).extend(int(i) for i in delivery_ids)


_queues: dict[int, Any] = {}


def use_queue(queue: Any) -> None:
    """The task queue this process sends deliveries with (the API's; else the settings')."""
    _queues[os.getpid()] = queue


def _queue() -> Any:
    pid = os.getpid()
    if pid not in _queues:
        from backend.queue import TaskQueue
        from backend.settings import get_settings

        _queues[pid] = TaskQueue(get_settings())
    return _queues[pid]


def send(delivery_ids: Iterable[int]) -> None:
    queue = _queue()
    for delivery_id in delivery_ids:
        queue.send(tasknames.DELIVER_WEBHOOK, int(delivery_id))


@event.listens_for(Session, "after_commit")
def _after_commit(session: Session) -> None:
    ids = session.info.pop(SEND_KEY, None)
    if ids:
        try:
            send(ids)
        except Exception:  # the watchdog sends them again
            log.exception("could not send webhook deliveries %s", ids)


@event.listens_for(Session, "after_rollback")
def _after_rollback(session: Session) -> None:
    session.info.pop(SEND_KEY, None)
