"""Each objective term, effort model and objective on hand-made values (supplement §4).

Q(d, ε) = d² when |d| > ε, else 0; every expected number is worked out in its comment.
"""

import numpy as np
import pytest

from worker.sim import EFFORTS as CONFIG_EFFORTS
from worker.sim import OBJECTIVES as CONFIG_OBJECTIVES
from worker.sim import objective as ob


def test_dead_zone():
    assert ob.dead_zone_sq(0.3, 0.05) == pytest.approx(0.09)
    assert ob.dead_zone_sq(-0.3, 0.05) == pytest.approx(0.09)
    assert ob.dead_zone_sq(0.04, 0.05) == 0.0


def test_head_term():
    # 0.1 Q(0.1; 0.05) + 0.1 Q(0.02; 0.05) = 0.1 × 0.01
    assert ob.head_term(0.1, 0.02) == pytest.approx(0.001)
    # 0.1 × 0.0036 + 0.1 × 0.0064
    assert ob.head_term(-0.06, 0.08) == pytest.approx(0.001)


def test_torso_term():
    # 0.01 Q(yaw 0.06; 0.05) + 0.1 Q(tilt 0.05; 0.1) = 0.01 × 0.0036
    assert ob.torso_term(0.06, 0.05) == pytest.approx(3.6e-5)
    # 0 + 0.1 × 0.04
    assert ob.torso_term(0.0, 0.2) == pytest.approx(0.004)


def test_velocity_term():
    # Q(1.4 − 1.25; 0.05) + Q(0.03; 0.05) = 0.0225
    assert ob.velocity_term(1.4, 0.03, 1.25) == pytest.approx(0.0225)
    # Q(−0.25; 0.05) + Q(0.1; 0.05) = 0.0625 + 0.01
    assert ob.velocity_term(1.0, -0.1, 1.25) == pytest.approx(0.0725)
    assert ob.velocity_term(1.29, 0.0, 1.25) == 0.0


def test_head_velocity_term():
    # 0.1 Q(0.2; 0.15 × 1.25 = 0.1875) + 0.1 Q(0.3; 0.2) = 0.004 + 0.009
    assert ob.head_velocity_term(0.2, 0.3, 1.25) == pytest.approx(0.013)
    # the along dead zone scales with the target: at 2 m/s it is 0.3
    assert ob.head_velocity_term(0.2, 0.0, 2.0) == 0.0


def _acc(**values):
    acc = np.zeros(ob.N_A)
    for name, v in values.items():
        acc[getattr(ob, f"A_{name.upper()}")] = v
    return acc


def test_effort_models_on_fixed_integrals():
    acc = _acc(metab=720.0, act2=3.0, tau2=7200.0)
    # metabolic: ∫E dt / (mass × d) = 720 / (72 × 5)
    assert ob.effort_value("metabolic", acc, 72.0, 5.0) == pytest.approx(2.0)
    # activation: 2 ∫Σa² dt / d = 2 × 3 / 5
    assert ob.effort_value("activation", acc, 72.0, 5.0) == pytest.approx(1.2)
    # torque: 1e-3 ∫Στ² dt / (mass × d) = 7.2 / 360
    assert ob.effort_value("torque", acc, 72.0, 5.0) == pytest.approx(0.02)
    # under a metre, the effort is taken over one metre: 720 / 72
    assert ob.effort_value("metabolic", acc, 72.0, 0.2) == pytest.approx(10.0)


def _eval(objective, effort="metabolic", **kw):
    args = dict(mass=72.0, distance=10.0, duration=10.0, target_speed=1.25, lived=10.0)
    args.update(kw)
    acc = _acc(
        metab=2160.0,
        act2=4.0,
        tau2=3600.0,
        fall=0.0,
        vel=0.5,
        head=0.25,
        headv=0.125,
        torso=0.0625,
        foot=0.001,
    )
    return ob.evaluate(objective, effort, 1.0, acc, **args)


def test_paper_objective_sums_effort_and_every_k_term():
    cost, terms = _eval("paper")
    # effort 2160 / (72 × 10) = 3
    assert terms == pytest.approx(
        {
            "effort": 3.0,
            "fall": 0.0,
            "vel": 0.5,
            "head": 0.25,
            "headv": 0.125,
            "torso": 0.0625,
            "foot": 0.001,
        }
    )
    assert list(terms) == list(ob.PAPER_TERMS)
    assert cost == pytest.approx(3.0 + 0.5 + 0.25 + 0.125 + 0.0625 + 0.001)


def test_the_chosen_effort_model_is_the_one_charged():
    assert _eval("paper", "activation")[1]["effort"] == pytest.approx(2 * 4.0 / 10.0)
    assert _eval("paper", "torque")[1]["effort"] == pytest.approx(1e-3 * 3600.0 / 720.0)


def test_bootstrap_objective_charges_time_lost_and_distance_short():
    cost, terms = _eval("bootstrap", distance=4.0, lived=6.5)
    # fall: 100 × (10 − 6.5); progress: 100 × (0.9 × 1.25 × 10 − 4) = 100 × 7.25
    assert set(terms) == {"effort", "fall", "vel", "progress"}
    assert terms["fall"] == pytest.approx(350.0)
    assert terms["progress"] == pytest.approx(725.0)
    # effort over 4 m: 2160 / (72 × 4)
    assert terms["effort"] == pytest.approx(7.5)
    assert cost == pytest.approx(7.5 + 350.0 + 0.5 + 725.0)


def test_paced_objective_adds_the_distance_short_of_target_minus_margin():
    _, terms = _eval("paced", distance=11.0)
    # goal (1.25 − 0.05) × 10 = 12 m; 100 × 1
    assert terms["progress"] == pytest.approx(100.0)
    assert _eval("paced", distance=12.5)[1]["progress"] == 0.0
    assert list(terms)[:-1] == list(ob.PAPER_TERMS)


def test_every_configurable_objective_and_effort_is_defined():
    assert set(ob.OBJECTIVES) == set(CONFIG_OBJECTIVES)
    assert set(ob.EFFORT_MODELS) == set(CONFIG_EFFORTS)


def test_a_non_finite_term_is_an_error():
    acc = _acc(vel=float("nan"))
    with pytest.raises(FloatingPointError):
        ob.evaluate(
            "paper",
            "metabolic",
            1.0,
            acc,
            mass=72.0,
            distance=1.0,
            duration=1.0,
            target_speed=1.0,
            lived=1.0,
        )


def test_paced_objective_charges_a_run_for_each_step_without_flight():
    cost_walk, walk = _eval("paced", distance=12.5)
    cost_run, run = _eval("paced", distance=12.5, gait="run", grounded_steps=3)
    # a walk has no flight term at all; a run pays W_FLIGHT = 10 per grounded step
    assert "flight" not in walk
    assert run["flight"] == pytest.approx(30.0)
    assert cost_run == pytest.approx(cost_walk + 30.0)
    assert _eval("paced", distance=12.5, gait="run")[1]["flight"] == 0.0
    # the bootstrap charges it too (a run's bootstrap must not settle on a grounded gait);
    # the supplement's objective has no such term
    assert _eval("bootstrap", gait="run", grounded_steps=3)[1]["flight"] == pytest.approx(30.0)
    assert "flight" not in _eval("bootstrap", grounded_steps=3)[1]
    assert "flight" not in _eval("paper", gait="run", grounded_steps=3)[1]
