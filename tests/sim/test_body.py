"""The body: mass, leg length, DOFs, planar variant, contact geometry, MJCF export."""

import mujoco
import numpy as np
import pytest

from worker.sim.body import (
    HEEL_RADIUS,
    PHYSICS_DISABLED,
    anthropometry,
    build_model,
    build_terrain_model,
    export_mjcf,
)

HINGES_3D = 30


def test_total_mass_and_bodies():
    m = build_model()
    assert m.nbody - 1 == 15
    assert float(np.sum(m.body_mass)) == pytest.approx(72.0, rel=1e-9)
    assert build_model(1.75, 90.0).body_mass.sum() == pytest.approx(90.0)


def test_leg_length_near_table_one():
    assert anthropometry().leg_length == pytest.approx(0.93, abs=0.01)
    assert anthropometry(1.90, 72).leg_length > anthropometry().leg_length


def test_dof_count_and_names():
    m = build_model()
    assert m.nv == 36
    names = [m.joint(j).name for j in range(m.njnt)]
    assert names[0] == "root" and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    for n in (
        "hip_flexion_l",
        "hip_adduction_r",
        "hip_rotation_l",
        "knee_flexion_r",
        "ankle_dorsiflexion_l",
        "ankle_inversion_r",
        "toe_extension_l",
        "back_bending",
        "neck_rotation",
        "shoulder_abduction_r",
        "elbow_pronation_l",
    ):
        assert n in names
    assert len(names) - 1 == HINGES_3D


def test_planar_variant_has_only_sagittal_dofs():
    m = build_model(planar=True)
    names = [m.joint(j).name for j in range(m.njnt)]
    assert m.nv == 17
    for n in names:
        assert not any(
            k in n
            for k in ("adduction", "rotation", "inversion", "abduction", "pronation", "bending")
        )
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            assert abs(m.jnt_axis[j][1]) == 1.0  # about the lateral axis


def test_standing_pose_touches_the_floor_with_flat_feet():
    m = build_model()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for side in "lr":
        heel = d.geom_xpos[m.geom(f"heel_{side}").id][2] - m.geom_size[m.geom(f"heel_{side}").id][0]
        ball = d.geom_xpos[m.geom(f"ball_{side}").id][2] - m.geom_size[m.geom(f"ball_{side}").id][0]
        assert heel == pytest.approx(0.0, abs=1e-6)
        assert ball == pytest.approx(0.0, abs=1e-6)


FEET = [f"{p}_{s}" for s in "lr" for p in ("heel", "ball", "toe")]


def _pairs(m) -> list[tuple[str, str]]:
    return [(m.geom(m.pair_geom1[i]).name, m.geom(m.pair_geom2[i]).name) for i in range(m.npair)]


@pytest.mark.parametrize("model", [1, 2, 3])
@pytest.mark.parametrize("planar", [False, True])
def test_only_the_feet_collide_and_only_with_the_ground(model, planar):
    m = build_model(planar=planar, model=model)
    # nothing in MuJoCo's broad phase: the explicit pairs are every collision there is
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()
    assert _pairs(m) == [("floor", foot) for foot in FEET]
    # the pairs carry what the geoms' mixing gave the dynamic contacts
    for i in range(m.npair):
        g = m.pair_geom2[i]
        assert m.pair_dim[i] == m.geom_condim[g] == 3
        assert list(m.pair_friction[i]) == [1.0, 1.0, 0.005, 0.0001, 0.0001]
        assert m.pair_margin[i] == 0.0 and m.pair_gap[i] == 0.0
        assert list(m.pair_solref[i]) == list(m.geom_solref[g])
        assert list(m.pair_solimp[i]) == list(m.geom_solimp[g])
    t = build_terrain_model(planar=planar, model=model)
    assert not t.geom_contype.any() and not t.geom_conaffinity.any()
    assert _pairs(t) == [("terrain", foot) for foot in FEET]


@pytest.mark.parametrize("model", [1, 2, 3])
def test_every_revision_steps_without_constraint_islands(model):
    for m in (build_model(model=model), build_terrain_model(model=model)):
        assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
        assert m.opt.disableflags == PHYSICS_DISABLED
        assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
        assert (m.opt.iterations, m.opt.ls_iterations) == (20, 10)


def test_export_round_trips():
    xml = export_mjcf()
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nv == 36
    assert m.body_mass.sum() == pytest.approx(72.0)


def test_rejects_absurd_person():
    with pytest.raises(ValueError, match="stature"):
        anthropometry(0.5, 72)
    with pytest.raises(ValueError, match="mass"):
        anthropometry(1.75, 500)


def _ball_above_toe_sole(m: mujoco.MjModel, toe_deg: float, side: str = "l") -> float:
    """With the toes bent up by `toe_deg` (the foot rolled heel-up over toes flat on the
    floor), the height of the ball cylinder's lowest point above the toe box's sole, in the
    toes' frame: 0 while the ball stays on the ground."""
    d = mujoco.MjData(m)
    d.qpos[m.joint(f"toe_extension_{side}").qposadr[0]] = np.deg2rad(toe_deg)
    mujoco.mj_kinematics(m, d)
    toes = m.body(f"toes_{side}").id
    rot = d.xmat[toes].reshape(3, 3)
    ball = m.geom(f"ball_{side}").id
    toe = m.geom(f"toe_{side}").id
    ball_z = (rot.T @ (d.geom_xpos[ball] - d.xpos[toes]))[2] - m.geom_size[ball][0]
    sole_z = (rot.T @ (d.geom_xpos[toe] - d.xpos[toes]))[2] - m.geom_size[toe][2]
    return float(ball_z - sole_z)


@pytest.mark.parametrize("toe_deg", [10.0, 20.0, 30.0])
def test_revision_three_rolls_the_foot_over_the_ball(toe_deg):
    """From revision 3 the toes' hinge lies on the ball's axis: a heel that rises (the toes
    bent up against the foot) leaves the ball on the ground beside the toes; before, the hinge
    at the ball's front edge lifted the ball, so the foot stood on its toe box alone and the
    single-contact foot term charged every heel-off."""
    assert _ball_above_toe_sole(build_model(model=3), toe_deg) == pytest.approx(0.0, abs=1e-9)
    assert _ball_above_toe_sole(build_model(model=2), toe_deg) > 0.005


def test_revisions_share_their_geometry_until_it_changes():
    one, three = build_model(model=1), build_model(model=3)
    assert build_model(model=2) is one
    assert three is not one
    poses = []
    for m in (one, three):
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        poses.append((d.geom_xpos[m.geom("toe_l").id].copy(), d.xpos[m.body("toes_l").id].copy()))
    # the toes' box stays where it was; only its hinge moved back by the ball's radius
    assert poses[1][0] == pytest.approx(poses[0][0], abs=1e-12)
    assert poses[0][1][0] - poses[1][1][0] == pytest.approx(HEEL_RADIUS, abs=1e-9)
