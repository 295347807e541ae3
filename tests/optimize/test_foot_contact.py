"""bench.foot_contact: which contact points touch, read off recorded body poses."""

import mujoco
import numpy as np
import pytest

from bench.foot_contact import lowest_points
from worker.sim.body import build_model


def _pose_recording(m: mujoco.MjModel, d: mujoco.MjData) -> dict:
    mujoco.mj_kinematics(m, d)
    return {
        "bodies": {
            "names": [m.body(b).name for b in range(1, m.nbody)],
            "pos": d.xpos[1:][None].copy(),
            "quat": d.xquat[1:][None].copy(),
        }
    }


@pytest.mark.parametrize("model", [2, 3])
def test_the_standing_foot_touches_on_all_three_points(model):
    m = build_model(model=model)
    d = mujoco.MjData(m)
    heights = lowest_points(m, _pose_recording(m, d), "left")[0]
    assert heights == pytest.approx(np.zeros(3), abs=1e-6)


def test_a_rolled_foot_leaves_the_heel_and_on_revision_two_the_ball():
    """The foot rolled heel-up by 20° over toes that stay flat: revision 3 keeps the ball on the
    floor (it rolls over it), revision 2 lifts it with the heel."""
    heights = {}
    for model in (2, 3):
        m = build_model(model=model)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        toes = m.body("toes_l").id
        hinge = d.xpos[toes].copy()
        # tip the whole body forward about the toes' hinge and bend the toes back by as much,
        # so that the toe box keeps its pose and the rest of the foot rotates heel-up
        a = np.deg2rad(20.0)
        quat = np.array([np.cos(a / 2), 0.0, np.sin(a / 2), 0.0])  # about +y: heel up
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        rot = rot.reshape(3, 3)
        root = d.qpos[:3].copy()
        d.qpos[:3] = hinge + rot @ (root - hinge)
        d.qpos[3:7] = quat
        d.qpos[m.joint("toe_extension_l").qposadr[0]] = a
        heights[model] = lowest_points(m, _pose_recording(m, d), "left")[0]
    for model in (2, 3):
        assert heights[model][0] > 0.02  # the heel is up
        assert heights[model][2] == pytest.approx(0.0, abs=1e-6)  # the toe box flat on the floor
    assert heights[3][1] == pytest.approx(0.0, abs=1e-6)
    assert heights[2][1] > 0.005
