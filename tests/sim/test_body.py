"""The body: mass, leg length, DOFs, planar variant, contact geometry, MJCF export."""

import mujoco
import numpy as np
import pytest

from worker.sim.body import anthropometry, build_model, export_mjcf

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


def test_only_the_feet_collide():
    m = build_model()
    colliding = [
        m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]
    ]
    assert sorted(colliding) == sorted(
        ["floor"] + [f"{p}_{s}" for p in ("heel", "ball", "toe") for s in "lr"]
    )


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
