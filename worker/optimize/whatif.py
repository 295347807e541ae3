"""What-if bodies for an optimization: the body changes a run optimizes under.

``gaitlab optimize`` and the curriculum take the same body options as ``gaitlab simulate``
(a weaker muscle group, another stature or mass, a load on the torso or the legs), so a user
can start from a shipped controller, change the body and re-optimize. The changes live in the
run's simulation configuration, so a resumed run keeps them and the reproduce command carries
them (``to_flags``).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

#: (flag, argparse attribute, SimConfig field)
FIELDS = (
    ("--stature", "stature", "stature"),
    ("--mass", "mass", "mass"),
    ("--extra-mass-torso", "extra_mass_torso", "extra_mass_torso"),
    ("--extra-mass-legs", "extra_mass_legs", "extra_mass_legs"),
)
FLAGS = (("--strength", "strength"), *((flag, attr) for flag, attr, _ in FIELDS))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "body changes (what-if studies; docs/model.md, Perturbations)"
    )
    group.add_argument(
        "--strength",
        action="append",
        metavar="NAME=F",
        help="a muscle or group's force × F, e.g. SOL=0.8 or plantarflexors=0.6 (repeatable)",
    )
    group.add_argument("--stature", type=float, metavar="M", help="stature [m]")
    group.add_argument("--mass", type=float, metavar="KG", help="body mass [kg]")
    group.add_argument("--extra-mass-torso", type=float, metavar="KG", help="kg added to the torso")
    group.add_argument("--extra-mass-legs", type=float, metavar="KG", help="kg added to each leg")


def changes_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The SimConfig changes the options give (empty without any); ValueError names the flag."""
    from worker.sim.cli import name_values

    changes: dict[str, Any] = {}
    if getattr(args, "strength", None):
        changes["strength"] = name_values("--strength", args.strength)
    for _flag, attr, field in FIELDS:
        value = getattr(args, attr, None)
        if value is not None:
            changes[field] = value
    return changes


def check(config_changes: Mapping[str, Any], build: Any) -> Any:
    """``build(**changes)`` with a SimConfig error's field renamed to its flag."""
    try:
        return build(**config_changes)
    except ValueError as exc:
        text = str(exc)
        for flag, _attr, field in (("--strength", "strength", "strength"), *FIELDS):
            if text.startswith(field):
                rest = text[len(field) :]
                rest = " " + rest[1:] if rest.startswith(".") else rest
                raise ValueError(f"{flag}{rest}") from exc
        raise


def to_flags(config: Mapping[str, Any], preset: Mapping[str, Any]) -> list[str]:
    """The options that turn the preset's body into the run's (for a reproduce command)."""
    out: list[str] = []
    strength = config.get("strength") or ()
    pairs = strength.items() if isinstance(strength, Mapping) else strength
    for name, factor in pairs:
        out += ["--strength", f"{name}={float(factor):g}"]
    for flag, _attr, field in FIELDS:
        if config.get(field) is not None and config.get(field) != preset.get(field):
            out += [flag, repr(float(config[field]))]
    return out


__all__ = ["FLAGS", "add_arguments", "changes_from_args", "check", "to_flags"]
