"""Named templates of staged runs: the curricula that made the gait library, as one submission.

Every gait of the library was made by chaining `python -m worker.optimize.curriculum` commands
(the `chain` in each controller file's metadata): bootstrap stages until the model walks on,
then the paper's objective over 10 s and 20 s rollouts, then the paced objective. A template
is that chain's stages on one model (the library went planar first and then 3D; a run keeps
its model, planar or 3D, from its preset, so a template runs every stage on that one), with
the preset and the start the chain began from.

A template fills a run's configuration: its preset and start unless the request gives them,
and its stages. A run field the request gives (e.g. `target_speed`, or `popsize` and
`generations` for a short try) applies to every stage of the template; a field neither gives
takes the run's default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

#: the starting values every library chain changed from the supplement's before its first
#: stage (`--set K_trunk=8 --set theta_ref=0.0 --set G_HFL=2.0`): a stiffer, upright trunk
#: and a stronger swing, without which the body pitches forward before its first step
DISCOVERY_START: dict[str, float] = {"K_trunk": 8.0, "theta_ref": 0.0, "G_HFL": 2.0}

#: the bootstrap stages' stopping tolerance in the curricula (pycma's default: a stage runs its
#: generations unless the search has collapsed), with no stagnation rule
CURRICULUM_TOLFUN = 1e-11


@dataclass(frozen=True)
class Template:
    name: str
    label: str
    description: str
    preset: str
    stages: tuple[dict[str, Any], ...]
    #: the run's fields the template sets unless the request does (e.g. its start)
    fields: dict[str, Any] = field(default_factory=dict)
    #: where the stages come from (the library chain)
    source: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "label": self.label,
            "description": self.description,
            "preset": self.preset,
            "fields": dict(self.fields),
            "stages": [dict(s) for s in self.stages],
            "source": self.source,
        }


def _stage(
    name: str,
    objective: str,
    duration: float,
    generations: int,
    sigma0: float,
    popsize: int,
    until: str | None = None,
) -> dict[str, Any]:
    return {
        "name": name,
        "objective": objective,
        "duration": duration,
        "generations": generations,
        "sigma0": sigma0,
        "popsize": popsize,
        "tolfun": CURRICULUM_TOLFUN,
        "stagnation_generations": None,
        "until": until,
    }


TEMPLATES: dict[str, Template] = {
    t.name: t
    for t in (
        Template(
            name="discover-walk",
            label="Discover a walk",
            description="From the supplement's initial values to a 20 s walk: bootstrap stages "
            "over 3 s and 5 s until the model walks on, the paper's objective over 10 s and "
            "20 s, then the paced objective to hold the target speed.",
            preset="walk-1.25",
            fields={"warm_start": {"values": dict(DISCOVERY_START)}},
            stages=(
                _stage("bootstrap 3 s", "bootstrap", 3.0, 60, 0.6, 24, until="no_fall"),
                _stage("bootstrap 5 s", "bootstrap", 5.0, 100, 0.4, 24, until="no_fall"),
                _stage("paper 10 s", "paper", 10.0, 60, 0.2, 16),
                _stage("paper 20 s", "paper", 20.0, 40, 0.12, 16),
                _stage("paced 20 s", "paced", 20.0, 30, 0.05, 16),
            ),
            source="the chain of walk-1.25 and walk-1.25-rev2 (data/controllers/)",
        ),
        Template(
            name="discover-run",
            label="Discover a run",
            description="From the supplement's initial values for running to a 20 s run: "
            "bootstrap stages over 3 s, 5 s and 10 s, then the paced objective over 10 s and "
            "20 s.",
            preset="run-3.0",
            fields={"warm_start": {"values": dict(DISCOVERY_START)}},
            stages=(
                _stage("bootstrap 3 s", "bootstrap", 3.0, 60, 0.6, 24, until="no_fall"),
                _stage("bootstrap 5 s", "bootstrap", 5.0, 100, 0.4, 24, until="no_fall"),
                _stage("bootstrap 10 s", "bootstrap", 10.0, 60, 0.3, 16),
                _stage("paced 10 s", "paced", 10.0, 40, 0.2, 16),
                _stage("paced 20 s", "paced", 20.0, 30, 0.1, 16),
            ),
            source="the chain of planar-run-3.0 and run-3.0 (data/controllers/)",
        ),
        Template(
            name="re-tune",
            label="Re-tune a gait",
            description="From a gait that walks (a library controller or a run's best) to "
            "another speed, effort or body: the paced objective over 10 s, then over 20 s.",
            preset="walk-1.25",
            fields={"warm_start": {"controller": "walk-1.25"}},
            stages=(
                _stage("paced 10 s", "paced", 10.0, 30, 0.1, 16),
                _stage("paced 20 s", "paced", 20.0, 30, 0.06, 16),
            ),
            source="the last stages of walk-1.0-rev2's chain (data/controllers/)",
        ),
    )
}
TEMPLATE_NAMES: tuple[str, ...] = tuple(TEMPLATES)
