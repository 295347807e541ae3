"""Model revision 2's parts on hand-made states (docs/model.md, "Model revisions")."""

import math

import numpy as np
import pytest

from catalogue.bodies import MODELS
from worker.sim import SimConfig, param_space, servos, simulate
from worker.sim import stops as st
from worker.sim.config import ConfigError
from worker.sim.rollout import Rollout

DEG = math.pi / 180.0
C_RAD = 0.3 * 180.0 / math.pi  # 0.3 N·m/° in N·m/rad


def test_geyer_stop_is_zero_inside_its_range():
    assert st.geyer_stop_torque(1, 10 * DEG, -5.0) == 0.0
    assert st.geyer_stop_torque(0, -45 * DEG, -5.0) == 0.0
    assert st.geyer_stop_torque(2, 15 * DEG, 5.0) == 0.0


def test_geyer_knee_stop_at_five_degrees_of_flexion():
    # knee at 3°: Δφ = 2°; at rest c Δφ = 0.3 × 2 = 0.6 N·m (+ flexing)
    assert st.geyer_stop_torque(1, 3 * DEG, 0.0) == pytest.approx(0.6)
    # extending further at 10°/s: 0.6 × (1 + 10) = 6.6 N·m
    assert st.geyer_stop_torque(1, 3 * DEG, -10 * DEG) == pytest.approx(6.6)
    # leaving the stop at 2°/s or faster: nothing (the bracket is clamped at 0)
    assert st.geyer_stop_torque(1, 3 * DEG, 2 * DEG) == 0.0
    assert st.geyer_stop_torque(1, 3 * DEG, 0.5 * DEG) == pytest.approx(0.3)


def test_geyer_hip_and_ankle_stops_at_his_angles():
    # hip at −52°: Δφ = 2° past −50°, extending at 4°/s: 0.6 × 5 = 3 N·m toward flexion
    assert st.geyer_stop_torque(0, -52 * DEG, -4 * DEG) == pytest.approx(3.0)
    # ankle at 23° dorsiflexion: 3° past 20°, at rest: 0.9 N·m toward plantarflexion
    assert st.geyer_stop_torque(2, 23 * DEG, 0.0) == pytest.approx(-0.9)
    # ankle at −41° plantarflexion, moving deeper at 1°/s: 0.3 × 2 = 0.6 N·m
    assert st.geyer_stop_torque(2, -41 * DEG, -1 * DEG) == pytest.approx(0.6)


def test_model_1_stop_is_unchanged():
    # spring beyond 0 rad with 1 N·m·s/rad damping while extending
    assert st.stop_torque(1, -0.1, -0.5) == pytest.approx(C_RAD * 0.1 + 0.5)
    assert st.joint_stop(1, 1, -0.1, -0.5) == st.stop_torque(1, -0.1, -0.5)
    assert st.joint_stop(2, 1, -0.1, -0.5) == st.geyer_stop_torque(1, -0.1, -0.5)


def test_capped_thigh_target_feeds_back_the_speed_error():
    space = param_space(SimConfig())
    par = space.vector(space.initial)
    # (π − 2.8) + 0.5 × 0.1 + 0.2 × (1.35 − 1.25) = 0.3415927 + 0.05 + 0.02
    assert servos.thigh_target(2, par, 0.1, 1.35, 1.25) == pytest.approx(math.pi - 2.8 + 0.07)
    # far ahead and fast: capped at 0.6 rad; far behind: at −0.35 rad
    assert servos.thigh_target(2, par, 2.0, 3.0, 1.25) == servos.THIGH_TARGET_MAX
    assert servos.thigh_target(2, par, -3.0, 0.0, 1.25) == servos.THIGH_TARGET_MIN


def test_servo_counts_its_positive_power_and_its_whole_torque():
    pw = np.zeros(1)
    # kp part 10 N·m, kd 2 N·m·s/rad at 3 rad/s: whole torque 10 − 6 = 4 N·m, power 12 W
    assert servos._counted(10.0, 2.0, 3.0, True, pw) == pytest.approx(4.0)
    assert pw[0] == pytest.approx(12.0)
    # model 1 counts the kp part only; a braking servo adds no power
    assert servos._counted(10.0, 2.0, -3.0, False, pw) == 10.0
    assert pw[0] == pytest.approx(12.0)


def test_model_is_validated():
    with pytest.raises(ConfigError, match="model"):
        SimConfig(model=max(MODELS) + 1)
    with pytest.raises(ConfigError, match="model"):
        SimConfig(model=True)


def test_model_2_changes_the_rollout_and_moves_the_hard_ranges_out():
    c1 = SimConfig(planar=False, duration=0.5)
    v = param_space(c1).initial
    assert simulate(v, c1).cost != simulate(v, c1.replace(model=2)).cost
    knee1 = Rollout(v, c1).m.joint("knee_flexion_l").range
    knee2 = Rollout(v, c1.replace(model=2)).m.joint("knee_flexion_l").range
    assert math.degrees(knee1[0]) == pytest.approx(-10.0)
    assert math.degrees(knee2[0]) == pytest.approx(-20.0)
    # the per-process model itself is untouched
    assert math.degrees(Rollout(v, c1).m.joint("knee_flexion_r").range[0]) == pytest.approx(-10.0)


def test_model_2_charges_the_work_the_joint_receives():
    from worker.sim import metabolics as me

    # heats as in model 1 (33.6195347 + 33.9348196); shortening heat and work (25 + 100) / ρ
    rate = me.muscle_rate_delivered(0.5, 0.5, 0.8, 1000.0, -0.1, 1.0, 0.5, 0.5)
    assert rate == pytest.approx(33.6195346748 + 33.9348196384 + 125.0 / 0.5, rel=1e-9)
    assert me.muscle_rate_delivered(0.5, 0.5, 0.8, 1000.0, -0.1, 1.0, 0.5, 1.0) == pytest.approx(
        me.muscle_rate(0.5, 0.5, 0.8, 1000.0, -0.1, 1.0, 0.5)
    )
