"""Heat rates at known points (supplement §3)."""

import math

import pytest

from worker.sim import metabolics as me


def test_activation_heat_endpoints():
    assert me.activation_heat(0.0, 1.0, 0.5) == pytest.approx(0.0)
    assert me.activation_heat(1.0, 2.0, 0.5) == pytest.approx(2.0 * (40 * 0.5 + 133 * 0.5))


def test_maintenance_heat_endpoints():
    assert me.maintenance_heat(0.0, 1.0, 1.0, 0.5) == pytest.approx(0.0)
    assert me.maintenance_heat(1.0, 1.0, 1.0, 0.3) == pytest.approx(74 * 0.3 + 111 * 0.7)


@pytest.mark.parametrize(
    "l,g",
    [
        (0.3, 0.5),
        (0.49, 0.5),
        (0.5, 0.5),
        (0.75, 0.75),
        (1.0, 1.0),
        (1.25, 0.5),
        (1.5, 0.0),
        (2.0, 0.0),
    ],
)
def test_length_dependence_pieces(l, g):
    assert me.g_length(l) == pytest.approx(g)


def test_shortening_heat_and_work_only_while_shortening():
    assert me.shortening_heat(100.0, -0.2) == pytest.approx(0.25 * 100 * 0.2)
    assert me.shortening_heat(100.0, 0.2) == 0.0
    assert me.positive_work(100.0, -0.2) == pytest.approx(20.0)
    assert me.positive_work(100.0, 0.3) == 0.0


def test_whole_body_rate_is_basal_plus_muscle_minimum():
    """A body at rest with every muscle at the minimum excitation spends B + Σ heat(u=a=0.01)."""
    from worker.sim import muscles as mu

    params, _ = mu.muscle_tables()
    body_mass = 72.0
    u = mu.U_MIN
    rest = me.basal_rate(body_mass) + sum(
        me.muscle_rate(u, u, 1.0, 0.0, 0.0, params[k, mu.P_MASS], params[k, mu.P_LAMBDA])
        for k in range(mu.N_MUSCLES)
    )
    expected_muscle = sum(
        params[k, mu.P_MASS]
        * (
            40 * params[k, mu.P_LAMBDA] * math.sin(math.pi * u / 2)
            + 133 * (1 - params[k, mu.P_LAMBDA]) * (1 - math.cos(math.pi * u / 2))
            + 74 * params[k, mu.P_LAMBDA] * math.sin(math.pi * u / 2)
            + 111 * (1 - params[k, mu.P_LAMBDA]) * (1 - math.cos(math.pi * u / 2))
        )
        for k in range(mu.N_MUSCLES)
    )
    assert rest == pytest.approx(1.51 * body_mass + expected_muscle)
    assert rest > 1.51 * body_mass
