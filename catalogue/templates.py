"""Named templates of staged runs: the curricula that made the gait library, as one submission.

Every gait of the library was made by chaining `python -m worker.optimize.curriculum` commands
(the `chain` in each controller file's metadata): bootstrap stages on the planar model until
it walks on, the paper's objective over 10 s, then the same on the 3D model from the planar
best, the paper's objective over 20 s and the paced objective. A template is that chain's
stages, each on its own body (a stage's `planar`: true for the planar model; null for the
run's, its preset's), with the preset, the model revision and the start the chain began from.

A template fills a run's configuration: its preset, model and start unless the request gives
them, and its stages. A run field the request gives (e.g. `target_speed`, `planar`, or
`popsize` and `generations` for a short try) applies to every stage of the template; a field
neither gives takes the run's default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from catalogue.stages import stage_name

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
    objective: str,
    duration: float,
    generations: int,
    sigma0: float,
    popsize: int,
    *,
    planar: bool = False,
    target_speed: float | None = None,
    effort: str | None = None,
) -> dict[str, Any]:
    """A stage of a library chain: its generations, σ₀ and population as the command gave
    them, pycma's default tolerances and no stagnation rule, as the curriculum runs a stage;
    `planar` a stage of the planar model (else the run's body); `target_speed` a stage's own
    (else the run's); `effort` a stage's own effort model, which the run's does not replace
    (else the run's)."""
    stage = {
        "objective": objective,
        "duration": duration,
        "planar": True if planar else None,
        "target_speed": target_speed,
        "effort": effort,
    }
    return {
        "name": stage_name(stage),
        "objective": objective,
        "effort": effort,
        "duration": duration,
        "planar": stage["planar"],
        "target_speed": target_speed,
        "generations": generations,
        "sigma0": sigma0,
        "popsize": popsize,
        "tolfun": CURRICULUM_TOLFUN,
        "stagnation_generations": None,
        "until": None,
    }


#: the model revision the library's latest walks (the -rev3 controllers) were made on
DISCOVERY_MODEL = 3
#: the discovery stages' effort model: min. activation finds the walk whose ankle dorsiflexes
#: through mid-stance (Geyer & Herr's soleus gain), which the metabolic stages after it keep
#: and make cheaper; metabolic stages from the start find a cheaper-looking vault over a
#: saturated soleus (docs/gaits/effort-models.md, "Metabolic from the min-activation walk")
DISCOVERY_EFFORT = "activation"

TEMPLATES: dict[str, Template] = {
    t.name: t
    for t in (
        Template(
            name="discover-walk",
            label="Discover a walk",
            description="From the supplement's initial values (a stiffer, upright trunk and a "
            "stronger swing) to a 20 s walk on model revision 3, as walk-1.25-rev3-act-start "
            "was made: under min. activation, on the planar model, bootstrap stages over 3 s "
            "and 5 s, then the paper's objective over 10 s; on the 3D model from the planar "
            "best (its own parameters at their start values), bootstrap stages over 3 s and "
            "5 s, the paper's objective over 10 s and 20 s and the paced objective; then under "
            "the run's effort (metabolic by default) the paper's objective over 20 s and three "
            "paced stages over 20 s. Each stage runs its generations (or until CMA-ES converges); stage k "
            "draws from the run's seed + k.",
            preset="walk-1.25",
            fields={"warm_start": {"values": dict(DISCOVERY_START)}, "model": DISCOVERY_MODEL},
            stages=(
                _stage("bootstrap", 3.0, 60, 0.6, 24, planar=True, effort=DISCOVERY_EFFORT),
                _stage("bootstrap", 5.0, 100, 0.4, 24, planar=True, effort=DISCOVERY_EFFORT),
                _stage("paper", 10.0, 60, 0.2, 16, planar=True, effort=DISCOVERY_EFFORT),
                _stage("bootstrap", 3.0, 50, 0.4, 24, effort=DISCOVERY_EFFORT),
                _stage("bootstrap", 5.0, 80, 0.3, 24, effort=DISCOVERY_EFFORT),
                _stage("paper", 10.0, 60, 0.2, 16, effort=DISCOVERY_EFFORT),
                _stage("paper", 20.0, 40, 0.12, 16, effort=DISCOVERY_EFFORT),
                _stage("paced", 20.0, 30, 0.05, 16, effort=DISCOVERY_EFFORT),
                _stage("paper", 20.0, 40, 0.08, 16),
                _stage("paced", 20.0, 30, 0.05, 16),
                _stage("paced", 20.0, 60, 0.05, 16),
                _stage("paced", 20.0, 100, 0.04, 16),
            ),
            source="the chain of walk-1.25-rev3-act-start "
            "(data/controllers/walk-1.25-rev3-act-start.json)",
        ),
        Template(
            name="discover-run",
            label="Discover a run",
            description="From the supplement's initial values for running to a 20 s run, as "
            "the library's run was made: on the planar model, bootstrap stages over 3 s, 5 s "
            "and 10 s and the paced objective over 20 s; on the 3D model from the planar best, "
            "bootstrap stages over 3 s and 5 s, the paced objective over 10 s and 20 s, a "
            "bootstrap stage over 20 s at 3.4 m/s (a target speed given for the run replaces "
            "it too), then the paced objective over 20 s at the run's speed. Each stage runs "
            "its generations (or until CMA-ES converges); stage k draws from the run's seed + k.",
            preset="run-3.0",
            fields={"warm_start": {"values": dict(DISCOVERY_START)}},
            stages=(
                _stage("bootstrap", 3.0, 60, 0.6, 24, planar=True),
                _stage("bootstrap", 5.0, 100, 0.4, 24, planar=True),
                _stage("bootstrap", 10.0, 60, 0.3, 16, planar=True),
                _stage("paced", 20.0, 40, 0.1, 16, planar=True),
                _stage("bootstrap", 3.0, 50, 0.4, 24),
                _stage("bootstrap", 5.0, 80, 0.3, 24),
                _stage("paced", 10.0, 40, 0.2, 16),
                _stage("paced", 20.0, 30, 0.1, 16),
                _stage("bootstrap", 20.0, 30, 0.08, 16, target_speed=3.4),
                _stage("paced", 20.0, 40, 0.06, 24),
            ),
            source="the chain of run-3.0 (data/controllers/run-3.0.json), whose first three "
            "commands made planar-run-3.0",
        ),
        Template(
            name="re-tune",
            label="Re-tune a gait",
            description="From a gait that walks (a library controller or a run's best) to "
            "another speed, effort or body: the paced objective over 10 s, then over 20 s.",
            preset="walk-1.25",
            fields={"warm_start": {"controller": "walk-1.25"}},
            stages=(
                _stage("paced", 10.0, 30, 0.1, 16),
                _stage("paced", 20.0, 30, 0.06, 16),
            ),
            source="the last stages of walk-1.0-rev2's chain (data/controllers/)",
        ),
    )
}
TEMPLATE_NAMES: tuple[str, ...] = tuple(TEMPLATES)
