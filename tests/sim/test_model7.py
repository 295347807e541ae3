"""Model revision 7: the toes' spring stiffens under the toe box's load, the plantar fascia's
windlass (docs/model.md, "Revision 7")."""

import math

import numpy as np
import pytest

from worker.optimize.library import load_controller, validate_controller
from worker.sim import SimConfig, servos, simulate
from worker.sim import kernel as K
from worker.sim.body import HEEL_RADIUS, TOE_BOX
from worker.sim.rollout import Rollout, windlass_gain

#: a loaded foot: its vertical GRF above 3 % of body weight (bench.foot_contact's)
LOADED_BW = 0.03


def test_the_toes_stiffness_grows_with_their_load_and_only_from_revision_7():
    assert servos.toe_stiffness(30.0, 0.0, 900.0) == 30.0  # revisions 1–6: Table 2's spring
    assert servos.toe_stiffness(30.0, 0.2, 0.0) == 30.0  # unloaded (swing): the same
    assert servos.toe_stiffness(30.0, 0.2, 500.0) == pytest.approx(130.0)
    assert servos.toe_stiffness(30.0, 0.2, -5.0) == 30.0  # a touch sensor never pulls


def test_the_windlass_gain_is_the_toe_boxs_lever_over_the_windlass_angle():
    lever = HEEL_RADIUS + TOE_BOX[0] / 2  # the box's centre ahead of the hinge on the ball
    seven = Rollout({}, SimConfig(model=7, duration=0.1))
    assert windlass_gain(seven.m) == pytest.approx(lever / servos.WINDLASS_ANGLE, rel=1e-6)
    assert seven.F[K.F_WINDLASS] == pytest.approx(lever / servos.WINDLASS_ANGLE, rel=1e-6)
    # the box's load about its centre never bends the toes past the angle: F l / (k0 + k_w F)
    k_w = windlass_gain(seven.m)
    for f in (100.0, 1000.0, 1e5):
        assert f * lever / servos.toe_stiffness(30.0, k_w, f) < servos.WINDLASS_ANGLE
    assert Rollout({}, SimConfig(model=6, duration=0.1)).F[K.F_WINDLASS] == 0.0


@pytest.fixture(scope="module")
def walks():
    """walk-1.25-rev6-robust-cp over 3 s, recorded, on revisions 6 and 7."""
    c = load_controller("walk-1.25-rev6-robust-cp")
    config = validate_controller(c).replace(duration=3.0, record=True)
    return c.values, {m: simulate(c.values, config.replace(model=m)) for m in (6, 7)}


def loaded(tr: dict, side: str) -> np.ndarray:
    t = np.asarray(tr["time"])
    return (np.asarray(tr["grf_bw"][f"{side}_vertical"]) > LOADED_BW) & (t >= 0.5)


def test_revision_7s_loaded_toes_stay_off_their_range_where_revision_6s_bend_onto_it(walks):
    _, runs = walks
    for model, expect_range in ((6, True), (7, False)):
        tr = runs[model].trajectories
        peaks, pushing = [], []
        for s, side in (("l", "left"), ("r", "right")):
            on = loaded(tr, side)
            peaks.append(np.max(np.asarray(tr["joint_angles_deg"][f"toe_extension_{s}"])[on]))
            hard = np.abs(np.asarray(tr["stop_torques_nm"]["hard"][f"toe_extension_{s}"]))
            pushing.append(np.mean(hard[on] > 0.5))
        if expect_range:  # Table 2's linear 30 N·m/rad: the toes reach their 30° range
            assert min(peaks) > 29.0 and min(pushing) > 0.05, (model, peaks, pushing)
        else:  # the windlass holds them near its 20°, and the range hardly ever pushes back
            assert max(peaks) < math.degrees(servos.WINDLASS_ANGLE) + 5.0, peaks
            assert max(pushing) < 0.02, pushing


def test_the_recorded_toe_spring_is_the_applied_one(walks):
    """Revision 6's recorded spring is Table 2's −k_p,toe θ; revision 7's is stiffer by the
    windlass wherever the toes carry load, and the same where they do not."""
    values, runs = walks
    kp = values.get("kp_toe", 30.0)
    for model in (6, 7):
        tr = runs[model].trajectories
        for s in ("l", "r"):
            q = np.radians(np.asarray(tr["joint_angles_deg"][f"toe_extension_{s}"]))
            spring = np.asarray(tr["toe_spring_nm"][f"toe_extension_{s}"])
            bent = np.abs(q) > 0.05
            k = -spring[bent] / q[bent]  # the stiffness each sample applied
            if model == 6:
                np.testing.assert_allclose(k, kp, rtol=2e-3)
            else:
                assert np.all(k >= kp * (1 - 2e-3)) and np.max(k) > 2 * kp, np.max(k)
