"""Request and response bodies of webhooks and their deliveries (pydantic only)."""

from __future__ import annotations

import datetime as dt
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from backend.kit.text import Text

#: the notices a webhook can be sent (webhook.test is sent on demand, to any webhook)
Event = Literal["run.state_changed", "run.criteria_met", "run.stagnated"]
EVENTS: tuple[Event, ...] = ("run.state_changed", "run.criteria_met", "run.stagnated")
TEST_EVENT = "webhook.test"
DEFAULT_STAGNATION = 20


class WebhookCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    url: Text = Field(
        min_length=1,
        max_length=2000,
        description="where the notices are POSTed: an http:// or https:// URL of a public host",
        examples=["https://lab.example.org/gaitlab-hook"],
    )
    description: Text = Field(default="", max_length=200)
    events: list[Event] = Field(
        default_factory=lambda: list(EVENTS),
        min_length=1,
        max_length=len(EVENTS),
        description="the notices it is sent (default: all)",
    )
    stagnation_generations: int = Field(
        default=DEFAULT_STAGNATION,
        ge=1,
        le=10_000,
        description="run.stagnated is sent after this many generations without improvement",
    )

    @field_validator("events")
    @classmethod
    def _unique(cls, events: list[str]) -> list[str]:
        if len(set(events)) != len(events):
            raise ValueError("lists an event twice")
        return events


class WebhookOut(BaseModel):
    id: int
    url: str
    description: str
    events: list[str]
    stagnation_generations: int
    created_at: dt.datetime


class WebhookCreated(WebhookOut):
    secret: str = Field(description="the signing secret, shown this once")


class WebhookList(BaseModel):
    items: list[WebhookOut]


class AttemptOut(BaseModel):
    attempt: int
    status_code: int | None
    error: str | None
    duration_ms: float
    created_at: dt.datetime


class DeliveryOut(BaseModel):
    id: int
    webhook_id: int
    run_id: int | None
    event: str
    state: Literal["pending", "delivered", "failed"]
    attempts: int
    next_attempt_at: dt.datetime | None
    created_at: dt.datetime
    finished_at: dt.datetime | None
    payload: dict[str, Any]
    log: list[AttemptOut]


class DeliveryList(BaseModel):
    items: list[DeliveryOut]
