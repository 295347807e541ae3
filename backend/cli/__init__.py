"""`gaitlab`: the service's commands, and the science commands of worker.sim / worker.optimize.

gaitlab up                      API + worker + watchdog on the embedded default
gaitlab api | worker | migrate  the pieces one at a time (docker-compose uses these)
gaitlab submit / runs / compare / watch / pause / resume / cancel / download   through the API
gaitlab rename / tag / notes / archive / delete / storage   organise runs
gaitlab speeds [RUN…]           the library and runs against speed, with a person's figures
gaitlab export RUN|FILE.json --format mot|sto --out FILE   a gait as an OpenSim file
gaitlab admin thin   thin the candidates of old finished runs (retention)
gaitlab admin users | create-user NAME | token NAME
gaitlab backup FILE | restore FILE   a consistent copy of the database, and back
gaitlab simulate | model | optimize | report    the science (see their --help)

Listings (runs, presets, admin users) take --json, or --format csv|tsv.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from backend.cli import admin, remote, science, serving
from backend.cli.common import DEFAULT_URL, Parser, UsageError, fail
from backend.cli.remote import api_client, watch
from backend.cli.science import SCIENCE
from backend.cli.serving import admin_token_file, local_admin, worker_command

__all__ = [
    "DEFAULT_URL",
    "SCIENCE",
    "Parser",
    "UsageError",
    "admin_token_file",
    "api_client",
    "build_parser",
    "fail",
    "local_admin",
    "main",
    "watch",
    "worker_command",
]


def build_parser() -> Parser:
    parser = Parser(
        prog="gaitlab", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for audience in (serving, admin, remote, science):  # the order of `gaitlab --help`
        audience.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SCIENCE:
        return science.dispatch(argv[0], argv[1:])
    if science.is_controller_export(argv):
        return science.dispatch_export(argv[1:])
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return 2
        return int(args.func(args) or 0)
    except UsageError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        return 130
    except Exception as exc:
        from backend.client import ApiError

        if isinstance(exc, ApiError):
            fields = "; ".join(f"{e['field']}: {e['reason']}" for e in exc.errors)
            return fail(f"{exc.status}: {fields or exc.detail}", 1)
        import httpx

        if isinstance(exc, httpx.HTTPError):
            return fail(f"cannot reach the API: {exc}", 1)
        raise
