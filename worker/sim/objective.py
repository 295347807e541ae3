"""The objective (supplement §4): the task terms, the effort models, and the objectives.

J = w_effort · E_effort + Σ over evaluations of the K terms. The K terms are summed by the
compiled loop (`kernel.py`) as the rollout goes, into the accumulators `A_*`, with the functions
below: every EVAL_INTERVAL_S of simulated time and at each heel strike, K_vel and K_headv at heel
strike only. After the rollout, `evaluate` turns the accumulators into the cost and its
breakdown under one of the `OBJECTIVES` (plain data) and one of the `EFFORT_MODELS`.

Q(d, ε) = d² when |d| > ε, else 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from numba import njit

# Accumulators the loop fills (the vector `A`).
(
    A_METAB,
    A_ACT2,
    A_TAU2,
    A_FALL,
    A_VEL,
    A_HEAD,
    A_HEADV,
    A_TORSO,
    A_FOOT,
    A_NEVAL,
) = range(10)
N_A = 12

EVAL_INTERVAL_S = 0.01  # supplement §4: every 20 physics steps of 0.5 ms

# --- the K terms' weights and dead zones (supplement §4) --------------------------------------
K_FALL = 100.0  # per evaluation with the COM below FALL_HEIGHT
FALL_HEIGHT = 0.7  # m
EPS_VEL = 0.05  # m/s, K_vel's dead zone along and across the heading
W_HEAD = 0.1  # K_head, per axis (sagittal, coronal)
EPS_HEAD = 0.05  # rad
W_HEADV = 0.1  # K_headv, per axis
HEADV_X_FRACTION = 0.15  # K_headv's dead zone along the heading, of the target speed
EPS_HEADV_Y = 0.2  # m/s, across it
W_HEADING = 0.01  # K_torso's pelvis-heading part
EPS_HEADING = 0.05  # rad
W_TILT = 0.1  # K_torso's upper-body tilt part
EPS_TILT = 0.1  # rad
K_FOOT = 0.001  # per foot on the ground on one contact point only
#: A step that does not come within this long (s) counts as one for K_vel and K_headv [ours]:
#: otherwise a body that stands still would never pay K_vel.
MAX_STEP_S = 1.0


@njit(cache=True)
def dead_zone_sq(d, e):
    """Q(d, ε): d² when |d| > ε, else 0."""
    if abs(d) > e:
        return d * d
    return 0.0


@njit(cache=True)
def head_term(sagittal, coronal):
    """K_head: the head's up vector against the world's, sagittal and coronal angles (rad)."""
    return W_HEAD * dead_zone_sq(sagittal, EPS_HEAD) + W_HEAD * dead_zone_sq(coronal, EPS_HEAD)


@njit(cache=True)
def torso_term(pelvis_yaw, tilt):
    """K_torso: the pelvis' heading error and the upper body's tilt from vertical (rad)."""
    return W_HEADING * dead_zone_sq(pelvis_yaw, EPS_HEADING) + W_TILT * dead_zone_sq(tilt, EPS_TILT)


@njit(cache=True)
def velocity_term(v_along, v_across, target_speed):
    """K_vel: the COM's velocity averaged over the previous step, along and across the heading."""
    return dead_zone_sq(v_along - target_speed, EPS_VEL) + dead_zone_sq(v_across, EPS_VEL)


@njit(cache=True)
def head_velocity_term(v_along_max, v_across_max, target_speed):
    """K_headv: the largest head velocity relative to the COM during the previous step."""
    return W_HEADV * dead_zone_sq(
        v_along_max, HEADV_X_FRACTION * target_speed
    ) + W_HEADV * dead_zone_sq(v_across_max, EPS_HEADV_Y)


# --- effort models -----------------------------------------------------------------------------
@dataclass(frozen=True)
class EffortModel:
    """E_effort = scale × the accumulator's integral / (body mass if per_kg) / distance."""

    name: str
    accumulator: int
    scale: float
    per_kg: bool


#: Efforts of a walk shorter than this (m) are taken over this distance, so that a body that
#: stands still does not divide by zero.
MIN_EFFORT_DISTANCE = 1.0
#: Scale of the "min. activation" effort, ∫Σa² dt per metre, and of the "min. torque" effort,
#: ∫Στ² dt per kg and metre: chosen so that a human-like walk at 1.25 m/s gives about the same
#: effort value as its metabolic cost of transport (a few units), so one w_effort fits all three.
ACTIVATION_EFFORT_SCALE = 2.0
TORQUE_EFFORT_SCALE = 1e-3

EFFORT_MODELS: dict[str, EffortModel] = {
    # metabolic energy per kg and metre, J/(kg·m)
    "metabolic": EffortModel("metabolic", A_METAB, 1.0, True),
    # ∫Σa² dt per metre, scaled
    "activation": EffortModel("activation", A_ACT2, ACTIVATION_EFFORT_SCALE, False),
    # ∫Στ² dt per kg and metre, scaled
    "torque": EffortModel("torque", A_TAU2, TORQUE_EFFORT_SCALE, True),
}


def effort_value(effort: str, acc: Sequence[float], mass: float, distance: float) -> float:
    """The effort model's value for a rollout's accumulators over `distance` metres."""
    model = EFFORT_MODELS[effort]
    d_eff = max(distance, MIN_EFFORT_DISTANCE)
    x = model.scale * acc[model.accumulator]
    return x / (mass * d_eff) if model.per_kg else x / d_eff


# --- objectives --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpeedGoal:
    """A distance goal of max(0, fraction × target speed − margin) × T metres, charged
    W_PROGRESS per metre short."""

    fraction: float = 1.0
    margin: float = 0.0

    def distance(self, target_speed: float, duration: float) -> float:
        return max(0.0, self.fraction * target_speed - self.margin) * duration


W_PROGRESS = 100.0  # per metre short of a speed goal
W_FALL_TIME = 100.0  # per second of the rollout lost to a fall (the "time_lost" fall model)
#: per step of a run that lands without a flight phase since the previous heel strike (the
#: "flight" term; runs only: a run is a gait with a flight phase in every stride)
W_FLIGHT = 10.0
#: the first heel strikes leave the start's stance and are not charged (as `flight_fraction`)
FLIGHT_FREE_STEPS = 2

#: the paper's terms, in the order the breakdown lists (and sums) them
PAPER_TERMS = ("effort", "fall", "vel", "head", "headv", "torso", "foot")


@dataclass(frozen=True)
class Objective:
    """An objective as data (its name and description are the catalogue's): which terms it sums (in order), how a fall is charged
    ("evaluations": K_fall at each evaluation after it; "time_lost": W_FALL_TIME per second
    lost), and an optional distance goal (the "progress" term, last)."""

    name: str
    terms: tuple[str, ...]
    fall: str
    goal: SpeedGoal | None


OBJECTIVES: dict[str, Objective] = {
    # the supplement's effort and K terms
    "paper": Objective("paper", PAPER_TERMS, "evaluations", None),
    # a fall costs 100 per second lost, slowness 100 per metre short of 90 % of the target
    # (and, for a run, W_FLIGHT per step landed without a flight phase)
    "bootstrap": Objective(
        "bootstrap", ("effort", "fall", "vel", "flight"), "time_lost", SpeedGoal(fraction=0.9)
    ),
    # the paper's terms plus 100 per metre short of (target − 0.05 m/s) × T
    # for a run, also W_FLIGHT per step landed without a flight phase
    "paced": Objective("paced", PAPER_TERMS + ("flight",), "evaluations", SpeedGoal(margin=0.05)),
}
#: the bootstrap objective's distance goal, of target speed × T
BOOTSTRAP_SPEED_FRACTION = OBJECTIVES["bootstrap"].goal.fraction  # type: ignore[union-attr]
#: m/s: the paced objective's distance goal is (target − this) × T, the edge of K_vel's dead zone
PACED_SPEED_MARGIN = OBJECTIVES["paced"].goal.margin  # type: ignore[union-attr]

_ACCUMULATED = {
    "vel": A_VEL,
    "head": A_HEAD,
    "headv": A_HEADV,
    "torso": A_TORSO,
    "foot": A_FOOT,
}


def evaluate(
    objective: str,
    effort: str,
    w_effort: float,
    acc: Sequence[float],
    *,
    mass: float,
    distance: float,
    duration: float,
    target_speed: float,
    lived: float,
    gait: str = "walk",
    grounded_steps: int = 0,
) -> tuple[float, dict[str, float]]:
    """The cost and its breakdown (term → value, in the objective's order).

    acc: the loop's accumulators; distance: metres covered along the heading; duration: the
    configured T (s); lived: the time (s) the rollout lasted before a fall (T without one);
    gait: "walk" or "run" (the "flight" term is a run's only, and absent from a walk's
    breakdown); grounded_steps: the heel strikes after the first FLIGHT_FREE_STEPS with no
    flight phase since the previous one.
    """
    spec = OBJECTIVES[objective]
    out: dict[str, float] = {}
    for term in spec.terms:
        if term == "effort":
            out[term] = w_effort * effort_value(effort, acc, mass, distance)
        elif term == "fall":
            if spec.fall == "evaluations":
                out[term] = acc[A_FALL]
            else:
                out[term] = W_FALL_TIME * (duration - lived)
        elif term == "flight":
            if gait == "run":
                out[term] = W_FLIGHT * grounded_steps
        else:
            out[term] = acc[_ACCUMULATED[term]]
    if spec.goal is not None:
        goal = spec.goal.distance(target_speed, duration)
        out["progress"] = W_PROGRESS * max(0.0, goal - distance)
    out = {k: float(v) for k, v in out.items()}
    if not all(math.isfinite(x) for x in out.values()):
        raise FloatingPointError("simulation produced a non-finite cost")
    return float(sum(out.values())), out
