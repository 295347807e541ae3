"""Each muscle equation at known points (supplement §2, Geyer & Herr 2010)."""

import math

import numpy as np
import pytest

from worker.sim import muscles as mu


def test_force_length_peak_and_width():
    assert mu.f_l(1.0) == pytest.approx(1.0)
    assert mu.f_l(1.0 + mu.W) == pytest.approx(0.05)
    assert mu.f_l(1.0 - mu.W) == pytest.approx(0.05)
    assert mu.f_l(1.2) < 1.0


def test_force_velocity_known_points():
    assert mu.f_v(0.0) == pytest.approx(1.0)
    assert mu.f_v(-1.0) == pytest.approx(0.0)
    # lengthening rises toward the eccentric enhancement N
    assert 1.0 < mu.f_v(0.1) < mu.f_v(0.5) < mu.f_v(5.0)
    assert mu.f_v(50.0) == pytest.approx(mu.N_FV, abs=0.02)


@pytest.mark.parametrize("v", np.linspace(-0.99, 0.99, 41))
def test_force_velocity_inversion_round_trips(v):
    assert mu.f_v_inverse(mu.f_v(v)) == pytest.approx(v, abs=1e-9)


def test_force_velocity_inversion_is_guarded():
    assert mu.f_v_inverse(-3.0) == -1.0
    assert mu.f_v_inverse(10.0) == 1.0
    assert math.isfinite(mu.f_v_inverse(mu.N_FV - 1e-12))


def test_series_element_reference_strain():
    lsl, f0 = 0.25, 1000.0
    assert mu.f_se(lsl * (1 + mu.EPS_REF), lsl, f0) == pytest.approx(f0)
    assert mu.f_se(lsl * 0.99, lsl, f0) == 0.0


def test_parallel_elements():
    f0 = 1000.0
    assert mu.f_hpe(1.0, f0) == 0.0
    assert mu.f_hpe(1.0 + mu.W, f0) == pytest.approx(f0)
    assert mu.f_lpe(1.0 - mu.W, f0) == 0.0
    assert mu.f_lpe(1.0 - mu.W - mu.W / 2, f0) == pytest.approx(f0)


def _angles(k, joint, theta):
    q = [0.3, 0.3, 0.0]
    q[joint] = theta
    return q


@pytest.mark.parametrize("k", range(mu.N_PER_LEG))
def test_length_at_reference_angles(k):
    params, geom = mu.muscle_tables()
    f0, lopt, lsl, _, _, rho = params[k]
    q = [0.0, 0.0, 0.0]
    for j in range(3):
        if geom[k, j, 0] != 0:
            q[j] = geom[k, j, 3]
    assert mu.mtu_length(geom[k], lopt, lsl, rho, *q) == pytest.approx(lopt + lsl)


@pytest.mark.parametrize("k", range(mu.N_PER_LEG))
def test_every_mtu_lengthens_against_its_action_and_pulls_with_it(k):
    params, geom = mu.muscle_tables()
    _, lopt, lsl, _, _, rho = params[k]
    for j in range(3):
        sign = geom[k, j, 0]
        if sign == 0:
            continue
        q = [geom[k, jj, 3] if geom[k, jj, 0] else 0.1 for jj in range(3)]
        base = mu.mtu_length(geom[k], lopt, lsl, rho, *q)
        q2 = list(q)
        # an extensor (sign +1) is stretched by flexion (+), a flexor by extension (−)
        q2[j] += 0.05 * sign
        assert mu.mtu_length(geom[k], lopt, lsl, rho, *q2) > base, (mu.MUSCLES[k], j)
        torque = -sign * mu.moment_arm(geom[k], j, q[j]) * 100.0
        assert np.sign(torque) == -sign  # an extensor's torque is extension (negative)


def test_table_masses_match_force_times_length():
    params, _ = mu.muscle_tables()
    for k in range(mu.N_PER_LEG):
        f0, lopt, _, mass, _, _ = params[k]
        assert f0 / 0.25e6 * lopt * 1060 == pytest.approx(mass, rel=0.05), mu.MUSCLES[k]


@pytest.mark.parametrize("k", [mu.SOL, mu.VAS, mu.HAM, mu.TA])
@pytest.mark.parametrize("a", [0.05, 0.5, 1.0])
def test_isometric_muscle_settles_at_its_force_balance(k, a):
    """Joints held, constant activation: the fibre settles where F_SE + F_LPE = a F0 f_l + F_HPE."""
    params, geom = mu.muscle_tables()
    f0, lopt, lsl, _, _, rho = params[k]
    lmtu = mu.mtu_length(geom[k], lopt, lsl, rho, 0.2, 0.2, 0.0)
    l_ce = lopt  # start away from balance
    for _ in range(3000):
        l_ce = mu.integrate_fibre(l_ce, lmtu, a, f0, lopt, lsl, 0.001)
    ln = l_ce / lopt
    lhs = mu.f_se(lmtu - l_ce, lsl, f0) + mu.f_lpe(ln, f0)
    rhs = a * f0 * mu.f_l(ln) + mu.f_hpe(ln, f0)
    assert lhs == pytest.approx(rhs, rel=1e-4, abs=1e-3 * f0)
    assert l_ce == pytest.approx(mu.equilibrium_fibre_length(lmtu, a, f0, lopt, lsl), rel=1e-4)


@pytest.mark.parametrize("k", [mu.SOL, mu.GAS, mu.HAM])
def test_implicit_fibre_update_is_stable_at_1ms(k):
    """A stretch-and-release with excitation steps: the 1 ms implicit step tracks a 0.05 ms
    reference without oscillation."""
    params, geom = mu.muscle_tables()
    f0, lopt, lsl, _, _, rho = params[k]

    def run(dt):
        n = int(round(0.6 / dt))
        l_ce, a = lopt, 0.01
        forces = []
        for i in range(n):
            t = i * dt
            u = 1.0 if 0.1 < t < 0.3 else 0.01
            a += (u - a) * (1 - math.exp(-dt / mu.TAU_ACT))
            theta = 0.6 * math.sin(2 * math.pi * 2.0 * t)
            lmtu = mu.mtu_length(geom[k], lopt, lsl, rho, theta, theta, theta * 0.5)
            l_ce = mu.integrate_fibre(l_ce, lmtu, a, f0, lopt, lsl, dt)
            forces.append(mu.f_se(lmtu - l_ce, lsl, f0))
        return np.array(forces)

    coarse = run(0.001)
    fine = run(0.00005)[::20]
    assert np.all(np.isfinite(coarse))
    err = np.abs(coarse - fine) / f0
    assert err.max() < 0.1, err.max()
    assert np.sqrt(np.mean(err**2)) < 0.02
    # no chatter: the 1 ms force has no more sign changes of its slope than the reference
    flips = lambda f: int(np.sum(np.diff(np.sign(np.diff(f))) != 0))  # noqa: E731
    assert flips(coarse) <= flips(fine) + 4


def test_the_loops_length_is_eq_11_and_its_arms_are_moment_arm_bit_for_bit():
    params, geom = mu.muscle_tables(1.1, 0.97)
    sines = mu.reference_sines(geom)
    arms = np.empty(3)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.5, 2.5, size=(50, 3)):
        for k in range(mu.N_MUSCLES):
            lopt, lsl, rho = params[k, mu.P_LOPT], params[k, mu.P_LSLACK], params[k, mu.P_RHO]
            length = mu.mtu_length_and_arms(geom[k], lopt, lsl, rho, sines[k], *q, arms)
            expected = lopt + lsl
            for j in range(3):
                sign, r, phim, phir = geom[k, j]
                if sign != 0.0:
                    expected += (
                        sign
                        * rho
                        * r
                        * (q[j] - phir if j == 0 else np.sin(q[j] - phim) - np.sin(phir - phim))
                    )
            assert length == pytest.approx(expected, rel=1e-13, abs=1e-15)
            assert mu.mtu_length(geom[k], lopt, lsl, rho, *q) == length
            for j in range(3):
                crosses = geom[k, j, 0] != 0.0
                assert arms[j] == (mu.moment_arm(geom[k], j, q[j]) if crosses else 0.0)
