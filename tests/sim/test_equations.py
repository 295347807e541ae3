"""Every equation of MODEL.md pinned at interior points, with numbers worked out by hand.

The expected values are literals computed from the supplement's constants, with the arithmetic
in the comments, never from the code under test: a changed constant (W, K_FV, the tendon's
exponent…), a changed exponent or a dropped term moves at least one of them. Normalisation
points (f_l(1) = 1, f_v(0) = 1, …) are in test_muscles.py; here are the points where a different
law would give a different number.
"""

import math

import pytest

from worker.sim import metabolics as me
from worker.sim import muscles as mu

REL = 1e-9


# --- muscle-tendon unit (supplement §2, Geyer & Herr 2010) -----------------------------------
@pytest.mark.parametrize(
    ("l", "expected"),
    [
        # exp(ln 0.05 · |(l − 1)/0.56|³): (0.2/0.56)³ = 0.0455539359; × −2.9957322736 = −0.1364673
        (1.2, 0.8724347648),
        (0.8, 0.8724347648),
        # (0.1/0.56)³ = 0.0056942420; × −2.9957322736 = −0.0170584; exp → 0.9830863
        (1.1, 0.9830862467),
        # (0.4/0.56)³ = 0.3644314869; × −2.9957322736 = −1.0917392; exp → 0.3356323
        (0.6, 0.3356322653),
    ],
)
def test_force_length(l, expected):
    assert mu.f_l(l) == pytest.approx(expected, rel=REL)


@pytest.mark.parametrize(
    ("v", "expected"),
    [
        # shortening: (1 + ṽ) / (1 − K ṽ), K = 5: 0.7 / 2.5
        (-0.3, 0.28),
        # 0.9 / 1.5
        (-0.1, 0.6),
        # lengthening: N + (N − 1)(ṽ − 1)/(7.56 K ṽ + 1), N = 1.5: 1.5 + 0.5·(−0.8)/8.56
        (0.2, 1.5 - 0.4 / 8.56),
        # 1.5 + 0.5·(−0.5)/19.9
        (0.5, 1.5 - 0.25 / 19.9),
    ],
)
def test_force_velocity(v, expected):
    assert mu.f_v(v) == pytest.approx(expected, rel=REL)
    assert mu.f_v_inverse(expected) == pytest.approx(v, rel=1e-9)


@pytest.mark.parametrize(
    ("strain", "expected"),
    [
        # F0 ((l_SE/l_slack − 1)/0.04)², F0 = 4000: (0.02/0.04)² = 0.25
        (0.02, 1000.0),
        # (0.01/0.04)² = 0.0625
        (0.01, 250.0),
        # (0.06/0.04)² = 2.25
        (0.06, 9000.0),
    ],
)
def test_series_element(strain, expected):
    assert mu.f_se(0.243 * (1 + strain), 0.243, 4000.0) == pytest.approx(expected, rel=REL)


def test_parallel_elements():
    # HPE: F0 ((l̃ − 1)/w)², w = 0.56: (0.28/0.56)² = 0.25
    assert mu.f_hpe(1.28, 1000.0) == pytest.approx(250.0, rel=REL)
    # (0.14/0.56)² = 0.0625
    assert mu.f_hpe(1.14, 1000.0) == pytest.approx(62.5, rel=REL)
    # LPE: F0 ((1 − w − l̃)/(w/2))²: (0.44 − 0.30)/0.28 = 0.5
    assert mu.f_lpe(0.30, 1000.0) == pytest.approx(250.0, rel=REL)
    # (0.44 − 0.37)/0.28 = 0.25
    assert mu.f_lpe(0.37, 1000.0) == pytest.approx(62.5, rel=REL)
    assert mu.f_lpe(0.45, 1000.0) == 0.0


def _row(name, side=0):
    mp, mg = mu.muscle_tables()
    k = side * mu.N_PER_LEG + mu.MUSCLES.index(name)
    return mp[k], mg[k]


def test_mtu_length_at_the_ankle():
    # SOL: l_opt + l_slack + ρ r (sin(θ − φ_M) − sin(φ_R − φ_M)), ρ = 0.5, r = 0.047,
    # φ_M = π/2 − 1.92 = −0.3492037, φ_R = π/2 − 1.40 = 0.1707963, θ = 0.1:
    # sin(0.4492037) = 0.4342480, sin(0.52) = 0.4968801 → 0.0235 × (−0.0626318) = −0.0014718
    p, g = _row("SOL")
    l = mu.mtu_length(g, p[mu.P_LOPT], p[mu.P_LSLACK], p[mu.P_RHO], 0.0, 0.0, 0.1)
    assert l == pytest.approx(0.280 - 0.0014718471, rel=1e-9)


def test_mtu_length_at_the_hip_and_knee():
    # HAM: hip ρ r (θ − φ_R), ρ = 0.7, r = 0.075, φ_R = π − 2.71 = 0.4315927: 0.0525 × 0.0684073
    # knee −ρ r (sin(θ − 0) − sin(0)), r = 0.047, θ = 0.4: −0.0329 × 0.3894183
    p, g = _row("HAM")
    l = mu.mtu_length(g, p[mu.P_LOPT], p[mu.P_LSLACK], p[mu.P_RHO], 0.5, 0.4, 0.0)
    assert l == pytest.approx(0.094 + 0.290 + 0.0035913857 - 0.0128118635, rel=1e-9)


def test_moment_arms():
    p, g = _row("GAS")
    # knee: r cos(θ − φ_M), φ_M = π − 2.44 = 0.7015927, θ = 0.3: 0.047 cos(−0.4015927)
    assert mu.moment_arm(g, 1, 0.3) == pytest.approx(0.047 * 0.9204396176, rel=1e-9)
    p, g = _row("GLU")
    # hip: the constant r
    assert mu.moment_arm(g, 0, 0.7) == pytest.approx(0.094, rel=REL)


def test_contractile_force_at_an_interior_state():
    # F_CE = a F0 f_l(l̃) f_v(ṽ): VAS, a = 0.5, l̃ = 1.2, v_CE = −0.1 v_max l_opt
    p, _ = _row("VAS")
    lopt = p[mu.P_LOPT]
    f0 = p[mu.P_F0]
    l_mtu = lopt * 1.2 + p[mu.P_LSLACK] * 1.02
    fse, fce = mu.mtu_forces(1.2 * lopt, l_mtu, 0.5, f0, lopt, p[mu.P_LSLACK], -0.1 * 10 * lopt)
    assert fce == pytest.approx(0.5 * 6000.0 * 0.8724347648 * 0.6, rel=1e-9)
    assert fse == pytest.approx(6000.0 * 0.25, rel=1e-8)


def test_activation_time_constant():
    assert mu.TAU_ACT == 0.01
    assert (mu.U_MIN, mu.U_MAX) == (0.01, 1.0)


# --- metabolics (supplement §3) --------------------------------------------------------------
S45 = math.sqrt(0.5)  # sin(π/4) = cos(π/4) = 0.70710678


def test_activation_heat():
    # mass [40 λ sin(πu/2) + 133 (1 − λ)(1 − cos(πu/2))], u = 0.5, λ = 0.5, mass 1:
    # 20 × 0.7071068 + 66.5 × 0.2928932 = 14.1421356 + 19.4773991
    assert me.activation_heat(0.5, 1.0, 0.5) == pytest.approx(33.6195346748, rel=1e-9)
    # SOL, mass 0.63, λ 0.81, u = 1: 0.63 × (32.4 + 133 × 0.19 × 1) = 0.63 × 57.67
    assert me.activation_heat(1.0, 0.63, 0.81) == pytest.approx(36.3321, rel=1e-8)


def test_maintenance_heat():
    # mass g(l̃) [74 λ sin(πa/2) + 111 (1 − λ)(1 − cos(πa/2))], a = 0.5, λ = 0.5, l̃ = 0.8:
    # 0.8 × (37 × 0.7071068 + 55.5 × 0.2928932) = 0.8 × (26.1629509 + 16.2555736)
    assert me.maintenance_heat(0.5, 0.8, 1.0, 0.5) == pytest.approx(33.9348196384, rel=1e-9)
    # l̃ = 1.2: g = −2.4 + 3 = 0.6
    assert me.maintenance_heat(0.5, 1.2, 1.0, 0.5) == pytest.approx(25.4511147288, rel=1e-9)


@pytest.mark.parametrize(("l", "g"), [(0.3, 0.5), (0.7, 0.7), (1.25, 0.5), (1.4, 0.2), (1.6, 0.0)])
def test_maintenance_length_dependence(l, g):
    assert me.g_length(l) == pytest.approx(g, rel=REL)


def test_shortening_heat_and_positive_work():
    # Ṡ = 0.25 F_CE (−v_CE), Ẇ = F_CE (−v_CE): F = 1000 N, v = −0.1 m/s
    assert me.shortening_heat(1000.0, -0.1) == pytest.approx(25.0, rel=REL)
    assert me.positive_work(1000.0, -0.1) == pytest.approx(100.0, rel=REL)
    assert me.shortening_heat(1000.0, 0.1) == 0.0
    assert me.positive_work(1000.0, 0.1) == 0.0


def test_muscle_rate_sums_all_four_terms():
    # u = a = 0.5, l̃ = 0.8, λ = 0.5, mass 1, F = 1000 N, v = −0.1 m/s:
    # 33.6195347 + 33.9348196 + 25 + 100
    rate = me.muscle_rate(0.5, 0.5, 0.8, 1000.0, -0.1, 1.0, 0.5)
    assert rate == pytest.approx(192.5543543133, rel=1e-9)
    # lengthening: heat only (no shortening heat, no negative work)
    rate = me.muscle_rate(0.5, 0.5, 0.8, 1000.0, 0.1, 1.0, 0.5)
    assert rate == pytest.approx(67.5543543133, rel=1e-9)


def test_basal_rate():
    # 1.51 W/kg × 72 kg
    assert me.basal_rate(72.0) == pytest.approx(108.72, rel=REL)


def test_servo_work_is_charged_at_a_muscles_efficiency():
    # model 2 (docs/model.md): a servo's positive work costs it / 0.25, the efficiency of muscle
    # doing positive work (Margaria 1968); the loop reads this constant
    assert me.SERVO_WORK_EFFICIENCY == 0.25
