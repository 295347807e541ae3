"""What every gaitlab command shares: the parser that fails in one line, and safe output.

Everything a command prints that came from a user (run names, labels, error messages that quote
the input) goes through `clean`: control characters (escape sequences, carriage returns, bidi
overrides) are dropped, and text handed to rich is a `Text`, never markup, so that a run named
`[link=…]` or `\\x1b]8;;…` prints as what it is."""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from collections.abc import Sequence
from typing import Any, NoReturn, TextIO

DEFAULT_URL = "http://127.0.0.1:8000"
FORMATS = ("table", "json", "csv", "tsv")

# C0 and C1 controls (tab and newline included: one value, one line), DEL, and the Unicode
# format characters that reorder or hide text (bidi embeddings, overrides and isolates, the
# zero-width joiners and marks).
CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u200b-\u200f\u202a-\u202e\u2066-\u2069\ufeff]")


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def clean(value: object) -> str:
    """A value as text that is safe to print on a terminal: no control characters."""
    return CONTROL.sub("", "" if value is None else str(value))


def fail(message: str, code: int = 2) -> int:
    print(f"gaitlab: {' '.join(clean(' '.join(str(message).split())).split())}", file=sys.stderr)
    return code


def say(*parts: object, file: TextIO | None = None) -> None:
    """print(), with every part cleaned."""
    print(*(clean(p) for p in parts), file=file or sys.stdout)


def add_format_options(p: argparse.ArgumentParser) -> None:
    """--format table|json|csv|tsv and --json, for every listing command."""
    p.add_argument(
        "--format",
        choices=FORMATS,
        default="table",
        help="table (default), json (the API's objects), csv or tsv (a header, then a row each)",
    )
    p.add_argument(
        "--json", dest="format", action="store_const", const="json", help="same as --format json"
    )


def print_listing(
    fmt: str,
    columns: Sequence[str],
    rows: Sequence[Sequence[object]],
    objects: Sequence[Any],
    *,
    footer: str | None = None,
) -> None:
    """A listing as a rich table (full width when piped), JSON (`objects`), CSV or TSV.

    The footer goes with the table only; machine-readable forms hold nothing but the data."""
    if fmt == "json":
        json.dump(list(objects), sys.stdout, indent=2)
        sys.stdout.write("\n")
        return
    if fmt in ("csv", "tsv"):
        writer = csv.writer(
            sys.stdout, delimiter="," if fmt == "csv" else "\t", lineterminator="\n"
        )
        writer.writerow(columns)
        writer.writerows([[clean(v) for v in row] for row in rows])
        return
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(*columns)
    for row in rows:
        table.add_row(*(Text(clean(v)) for v in row))
    # Piped, rich would squeeze the table into 80 columns; the table's own width is wanted.
    console = Console() if sys.stdout.isatty() else Console(width=100_000, no_color=True)
    console.print(table)
    if footer:
        say(footer)
