"""Table 1 of the supplement (MODEL.md §2), transcribed here by hand, against the code's tables:
a changed force, length, mass, fibre-type fraction, moment arm, angle or ρ fails here."""

import math

import numpy as np
import pytest

from worker.sim import muscles as mu

PI = math.pi
# MTU: F0, l_opt, l_slack, mass, λ, ρ; joints: {joint: (r, φ_M, φ_R)} with the MTU's action
TABLE_1 = {
    "SOL": (4000, 0.037, 0.243, 0.63, 0.81, 0.5, {"ankle": (0.047, PI / 2 - 1.92, PI / 2 - 1.40)}),
    "TA": (800, 0.056, 0.225, 0.19, 0.70, 0.7, {"ankle": (0.037, PI / 2 - 1.40, PI / 2 - 1.92)}),
    "GAS": (
        1500,
        0.047,
        0.374,
        0.30,
        0.54,
        0.7,
        {"knee": (0.047, PI - 2.44, PI - 2.88), "ankle": (0.047, PI / 2 - 1.92, PI / 2 - 1.40)},
    ),
    "VAS": (6000, 0.075, 0.215, 1.90, 0.50, 0.7, {"knee": (0.056, PI - 2.88, PI - 2.18)}),
    "HAM": (
        3000,
        0.094,
        0.290,
        1.20,
        0.44,
        0.7,
        {"hip": (0.075, 0.0, PI - 2.71), "knee": (0.047, 0.0, 0.0)},
    ),
    "RF": (
        1000,
        0.075,
        0.281,
        0.32,
        0.423,
        0.7,
        {"hip": (0.094, 0.0, 0.0), "knee": (0.056, PI - 2.88, PI - 2.18)},
    ),
    "GLU": (1500, 0.103, 0.122, 0.65, 0.50, 0.5, {"hip": (0.094, 0.0, PI - 2.62)}),
    "HFL": (2000, 0.103, 0.094, 0.87, 0.50, 0.5, {"hip": (0.094, 0.0, 0.0)}),
}
# +1: the MTU extends the joint (plantarflexes the ankle); −1: it flexes (dorsiflexes) it
ACTION = {
    ("SOL", "ankle"): 1,
    ("TA", "ankle"): -1,
    ("GAS", "knee"): -1,
    ("GAS", "ankle"): 1,
    ("VAS", "knee"): 1,
    ("HAM", "hip"): 1,
    ("HAM", "knee"): -1,
    ("RF", "hip"): -1,
    ("RF", "knee"): 1,
    ("GLU", "hip"): 1,
    ("HFL", "hip"): -1,
}
JOINT = {"hip": 0, "knee": 1, "ankle": 2}


def test_sixteen_mtus_in_a_fixed_order():
    mp, mg = mu.muscle_tables()
    assert mp.shape == (16, 6) and mg.shape == (16, 3, 4)
    assert mu.MUSCLES == ("SOL", "TA", "GAS", "VAS", "HAM", "RF", "GLU", "HFL")
    assert mu.muscle_names()[:2] == ["SOL_l", "TA_l"] and mu.muscle_names()[8] == "SOL_r"
    assert mu.JOINTS == ("hip", "knee", "ankle")


@pytest.mark.parametrize("name", list(TABLE_1))
@pytest.mark.parametrize("side", [0, 1])
def test_table_1(name, side):
    mp, mg = mu.muscle_tables()
    k = side * 8 + mu.MUSCLES.index(name)
    f0, lopt, lslack, mass, lam, rho, joints = TABLE_1[name]
    assert mp[k] == pytest.approx([f0, lopt, lslack, mass, lam, rho], rel=1e-12)
    for joint, j in JOINT.items():
        if joint not in joints:
            assert mg[k, j, 0] == 0.0
            continue
        r, phim, phir = joints[joint]
        assert mg[k, j] == pytest.approx(
            [ACTION[(name, joint)], r, phim, phir], rel=1e-12, abs=1e-12
        )


def test_scaling_with_body_mass_and_leg_length():
    base, geom = mu.muscle_tables()
    mp, mg = mu.muscle_tables(mass_scale=8.0, length_scale=2.0)
    # forces ∝ mass^(2/3) = 4, lengths and arms ∝ leg length = 2, muscle mass ∝ force × length
    assert np.allclose(mp[:, mu.P_F0], 4.0 * base[:, mu.P_F0])
    assert np.allclose(mp[:, mu.P_LOPT], 2.0 * base[:, mu.P_LOPT])
    assert np.allclose(mp[:, mu.P_LSLACK], 2.0 * base[:, mu.P_LSLACK])
    assert np.allclose(mp[:, mu.P_MASS], 8.0 * base[:, mu.P_MASS])
    assert np.allclose(mp[:, mu.P_LAMBDA], base[:, mu.P_LAMBDA])
    assert np.allclose(mg[:, :, 1], 2.0 * geom[:, :, 1])
    assert np.allclose(mg[:, :, 2:], geom[:, :, 2:])
