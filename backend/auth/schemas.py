"""Request and response bodies of users and API tokens (pydantic only: no database, no
FastAPI)."""

from __future__ import annotations

import datetime as dt

from pydantic import BaseModel, ConfigDict, Field

from backend.kit.text import Text


class UserOut(BaseModel):
    id: int
    name: str
    is_admin: bool


class UserCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.@-]+$")
    is_admin: bool = False


class UserCreated(BaseModel):
    user: UserOut
    token: str


class UserList(BaseModel):
    items: list[UserOut]


class TokenCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: Text = Field(default="", max_length=100)


class TokenOut(BaseModel):
    id: int
    name: str
    created_at: dt.datetime
    last_used_at: dt.datetime | None
    revoked_at: dt.datetime | None


class TokenCreated(BaseModel):
    id: int
    name: str
    token: str
    created_at: dt.datetime


class TokenList(BaseModel):
    items: list[TokenOut]
