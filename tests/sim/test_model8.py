"""Model revision 8: the ankle's dorsiflexion stop at 30° instead of Geyer's 20° (docs/model.md,
"Revision 8")."""

import math

import numpy as np
import pytest

from worker.optimize.library import load_controller, validate_controller
from worker.sim import SimConfig, simulate
from worker.sim import stops as st
from worker.sim.rollout import Rollout

DEG = math.pi / 180.0


def test_revision_8s_ankle_dorsiflexes_to_30_degrees_before_its_stop_pushes_back():
    assert st.joint_stop(7, 2, 25 * DEG, 0.0) == pytest.approx(-1.5)  # 5° past Geyer's 20°
    assert st.joint_stop(8, 2, 25 * DEG, 0.0) == 0.0
    assert st.joint_stop(8, 2, 33 * DEG, 0.0) == pytest.approx(-0.9)  # 3° past 30°
    # driven into it at 2°/s the stop pushes three times as hard, as revision 2's does
    assert st.joint_stop(8, 2, 33 * DEG, 2 * DEG) == pytest.approx(-2.7)


def test_revision_8_changes_nothing_else_in_the_stops():
    for j, angles in ((0, (-60, -45, 100, 130)), (1, (-3, 2, 10, 170)), (2, (-50, -41, -10, 15))):
        for a in angles:
            for dq in (-0.5, 0.0, 0.5):
                assert st.joint_stop(8, j, a * DEG, dq) == st.joint_stop(7, j, a * DEG, dq)


def test_revision_8s_hard_guard_moves_out_with_its_stop():
    for model, hi in ((7, 35.0), (8, 45.0)):  # each 15° beyond its stop
        m = Rollout({}, SimConfig(model=model, duration=0.1)).m
        for side in ("l", "r"):
            lo_rad, hi_rad = m.joint(f"ankle_dorsiflexion_{side}").range
            assert math.degrees(hi_rad) == pytest.approx(hi)
            assert math.degrees(lo_rad) == pytest.approx(
                st.GUARD_RANGES_DEG["ankle_dorsiflexion"][0]
            )


def test_revision_8_moves_as_revision_7_until_an_ankle_passes_20_degrees():
    """walk-1.25-rev6-robust-cp's first step loads its right ankle past 20° (0.14 s): until then
    both revisions move bit for bit alike, and from then on revision 8's stop holds back less."""
    c = load_controller("walk-1.25-rev6-robust-cp")
    config = validate_controller(c).replace(duration=0.5, record=True)
    seven = simulate(c.values, config.replace(model=7)).trajectories
    eight = simulate(c.values, config.replace(model=8)).trajectories
    ankle7 = np.asarray(seven["joint_angles_deg"]["ankle_dorsiflexion_r"])
    first = int(np.argmax(ankle7 > 20.0))
    assert first > 0 and ankle7[first] > 20.0
    for key in ("knee_flexion_l", "ankle_dorsiflexion_r", "hip_flexion_r"):
        np.testing.assert_array_equal(
            np.asarray(eight["joint_angles_deg"][key])[:first],
            np.asarray(seven["joint_angles_deg"][key])[:first],
        )
    stop7 = np.asarray(seven["stop_torques_nm"]["soft"]["ankle_dorsiflexion_r"])
    stop8 = np.asarray(eight["stop_torques_nm"]["soft"]["ankle_dorsiflexion_r"])
    assert stop7.min() < -50.0  # revision 7's stop props the landing ankle
    assert stop8.min() > stop7.min()
    ankle8 = np.asarray(eight["joint_angles_deg"]["ankle_dorsiflexion_r"])
    assert ankle8.max() > ankle7.max()  # and revision 8's ankle goes further
