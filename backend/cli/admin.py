"""Administration, straight on the database: `gaitlab admin`, `backup`, `restore`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from backend.cli.common import Parser, add_format_options, fail, print_listing, say


def cmd_admin(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from backend.auth import service as auth
    from backend.db import database_for
    from backend.models import User
    from backend.settings import get_settings

    database = database_for(get_settings())
    if args.admin_command == "thin":
        try:
            return _thin(args, database)
        finally:
            database.dispose()
    try:
        with database.write() as session:
            if args.admin_command == "users":
                users = list(session.scalars(select(User).order_by(User.id)))
                print_listing(
                    args.format,
                    ["id", "name", "role"],
                    [[u.id, u.name, "admin" if u.is_admin else "user"] for u in users],
                    [{"id": u.id, "name": u.name, "is_admin": u.is_admin} for u in users],
                )
                return 0
            if args.admin_command == "create-user":
                try:
                    user = auth.create_user(session, args.name, is_admin=args.admin)
                except auth.NameTaken:
                    return fail(f"a user named {args.name!r} exists", 1)
            else:
                found = session.scalar(select(User).where(User.name == args.name))
                if found is None:
                    return fail(f"no user named {args.name!r}", 1)
                user = found
            _, token = auth.issue_token(session, user, args.label)
            say(token)
            return 0
    finally:
        database.dispose()


def _thin(args: argparse.Namespace, database: Any) -> int:
    from backend.runs import retention
    from backend.settings import get_settings

    settings = get_settings()
    after = settings.retention_after_days if args.after_days is None else args.after_days
    keep = settings.retention_keep_generations if args.keep is None else args.keep
    if after <= 0:
        return fail(
            "retention is off: give --after-days DAYS or set GAITLAB_RETENTION_AFTER_DAYS", 1
        )
    thinned = retention.thin(
        database, after_days=after, keep_generations=keep, dry_run=args.dry_run
    )
    verb = "would remove" if args.dry_run else "removed"
    print_listing(
        args.format,
        ["run", f"candidates {verb}"],
        [[t.run_id, t.candidates] for t in thinned],
        [{"run_id": t.run_id, "candidates": t.candidates} for t in thinned],
        footer=f"{sum(t.candidates for t in thinned)} candidates of {len(thinned)} runs "
        f"finished over {after:g} days ago {verb}; every generation keeps its summary and "
        f"best, the last {keep} every candidate",
    )
    return 0


def cmd_backup(args: argparse.Namespace) -> int:
    from backend import backup
    from backend.settings import get_settings

    try:
        say(backup.backup(str(get_settings().database_url), Path(args.file), force=args.force))
    except backup.BackupError as exc:
        return fail(f"backup: {exc}", 1)
    return 0


def cmd_restore(args: argparse.Namespace) -> int:
    from backend import backup
    from backend.settings import get_settings

    try:
        say(backup.restore(Path(args.file), str(get_settings().database_url), force=args.force))
    except backup.BackupError as exc:
        return fail(f"restore: {exc}", 1)
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("admin", help="manage users and tokens directly in the database")
    admin = p.add_subparsers(
        dest="admin_command", metavar="ACTION", required=True, parser_class=Parser
    )
    q = admin.add_parser("users", help="list users")
    add_format_options(q)
    q = admin.add_parser("create-user", help="create a user and print a token for it")
    q.add_argument("name")
    q.add_argument("--admin", action="store_true")
    q.add_argument("--label", default="created with gaitlab admin")
    q = admin.add_parser("token", help="print a new token for a user")
    q.add_argument("name")
    q.add_argument("--label", default="created with gaitlab admin")
    q = admin.add_parser(
        "thin",
        help="thin the candidates of old generations of finished runs (each generation keeps "
        "its summary and its best)",
    )
    q.add_argument(
        "--after-days",
        type=float,
        help="runs finished more than DAYS ago (default $GAITLAB_RETENTION_AFTER_DAYS)",
        metavar="DAYS",
    )
    q.add_argument(
        "--keep",
        type=int,
        help="the last N generations keep every candidate "
        "(default $GAITLAB_RETENTION_KEEP_GENERATIONS)",
        metavar="N",
    )
    q.add_argument("--dry-run", action="store_true", help="count only, remove nothing")
    add_format_options(q)
    p.set_defaults(func=cmd_admin)

    p = sub.add_parser(
        "backup", help="write a consistent copy of the database to FILE (while it runs)"
    )
    p.add_argument("file", metavar="FILE")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=cmd_backup)

    p = sub.add_parser(
        "restore", help="replace the database by the backup FILE (API and workers stopped)"
    )
    p.add_argument("file", metavar="FILE")
    p.add_argument(
        "--force", action="store_true", help="replace a database that holds users or runs"
    )
    p.set_defaults(func=cmd_restore)
