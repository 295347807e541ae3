"""Text that can be stored: PostgreSQL refuses a NUL character in text and JSON values (and
SQLite would keep it), so every free-text field and filter refuses it with a 422 naming it."""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator


def no_nul(value: str) -> str:
    if "\x00" in value:
        raise ValueError("must not contain a NUL character")
    return value


Text = Annotated[str, AfterValidator(no_nul)]
