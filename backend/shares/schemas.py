"""Request and response bodies of share links."""

from __future__ import annotations

import datetime as dt

from pydantic import BaseModel, ConfigDict, Field

from backend.kit.text import Text
from backend.runs.schemas import RunOut


class ShareCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: Text = Field(default="", max_length=200)


class ShareOut(BaseModel):
    id: int
    run_id: int
    label: str
    created_at: dt.datetime
    revoked_at: dt.datetime | None


class ShareCreated(ShareOut):
    token: str
    url: str


class ShareList(BaseModel):
    items: list[ShareOut]


class SharedRun(BaseModel):
    run_id: int
    run: RunOut
