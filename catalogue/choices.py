"""The gaits, effort models and objectives a run chooses from, each with its one-line description.

Names only: the cost terms and the effort models' formulas live in `worker/sim`; what a name
means for the simulation is written there. The dashboard's selects and their help, the command
lines' choices and the API's validation all read these tuples.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Choice:
    """One option of a run's configuration: its name, as the API and the files spell it."""

    name: str
    label: str
    description: str


@dataclass(frozen=True)
class Gait(Choice):
    #: the target speeds (m/s) a run of this gait takes, both ends included
    speed_min: float = 0.0
    speed_max: float = 0.0


GAIT_CHOICES: tuple[Gait, ...] = (
    Gait("walk", "Walk", "walking: one foot on the ground at all times", 0.5, 2.2),
    Gait("run", "Run", "running: a flight phase in every stride", 1.8, 6.0),
)

EFFORT_CHOICES: tuple[Choice, ...] = (
    Choice(
        "metabolic",
        "Metabolic energy",
        "the muscles' metabolic energy per kilogram and metre (the paper's effort)",
    ),
    Choice("activation", "Minimum activation", "the squared muscle activations (a baseline)"),
    Choice("torque", "Minimum torque", "the squared joint torques (a baseline)"),
)

#: "paper": the supplement's objective (effort + K terms). "bootstrap": a shaped objective for
#: a controller that does not walk yet, e.g. the supplement's initial values in this body, which
#: fall within 2 s: under the paper's objective CMA-ES first learns to stop and stand (a fall
#: costs far more than any slowness), a deep local optimum. The bootstrap cost charges a fall
#: 100 per second lost instead of 100 per 10 ms, and 100 per metre short of 90 % of the target
#: speed, so walking on until a late fall beats standing; its result seeds a run with the paper's
#: objective. "paced": the paper's objective plus 100 per metre short of (target − 0.05 m/s) × T,
#: i.e. the average speed must meet the same bar K_vel sets each step. Under the paper's
#: objective alone a gait that already walks trades speed for posture and effort (K_vel is
#: evaluated once a step, K_head and K_torso every 10 ms), drifting well below its target; the
#: paced objective keeps the paper's terms and holds the target speed. For a run, bootstrap and
#: paced also charge 10 per step landed without a flight phase (after the first two): without
#: it a run drifts toward a grounded gait, which the objective would otherwise score as well.
OBJECTIVE_CHOICES: tuple[Choice, ...] = (
    Choice(
        "paper",
        "Paper",
        "The paper’s objective: effort plus speed, head stability and a heavy cost for a fall.",
    ),
    Choice(
        "bootstrap",
        "Bootstrap",
        "For a controller that does not walk yet: a fall costs 100 per second lost, slowness "
        "100 per metre short. A run also pays 10 per step without a flight phase.",
    ),
    Choice(
        "paced",
        "Paced",
        "The paper’s objective plus 100 per metre short of the target speed on average; holds "
        "the speed. A run also pays 10 per step without a flight phase.",
    ),
)

GAITS: tuple[str, ...] = tuple(g.name for g in GAIT_CHOICES)
EFFORTS: tuple[str, ...] = tuple(e.name for e in EFFORT_CHOICES)
OBJECTIVES: tuple[str, ...] = tuple(o.name for o in OBJECTIVE_CHOICES)
DEFAULT_OBJECTIVE = "paper"
DEFAULT_EFFORT = "metabolic"


def gait(name: str) -> Gait:
    """The gait of that name; KeyError for another."""
    for g in GAIT_CHOICES:
        if g.name == name:
            return g
    raise KeyError(name)
