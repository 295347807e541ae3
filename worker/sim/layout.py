"""Where the compiled loop finds the body: indices into its joint and body address tables.

The rollout resolves each name below to the model's qpos/dof addresses (-1 where the planar
model lacks the DOF) and body ids once; the compiled modules index those tables by these
constants.
"""

from __future__ import annotations

from catalogue.world import PUSH_BODIES

# Centre joints, then per side (left, then right) the side joints, N_SIDE_JOINTS each.
J_BACK_FLEX, J_BACK_BEND, J_BACK_ROT, J_NECK_FLEX, J_NECK_BEND, J_NECK_ROT = range(6)
N_CENTRE_JOINTS = 6
(
    SH_FLEX,
    SH_ABD,
    SH_ROT,
    EL_FLEX,
    EL_PRON,
    HIP_FLEX,
    HIP_ADD,
    HIP_ROT,
    KNEE,
    ANKLE,
    ANKLE_INV,
    TOE,
) = range(12)
N_SIDE_JOINTS = 12
N_JOINTS = N_CENTRE_JOINTS + 2 * N_SIDE_JOINTS
SIDE_JOINT_NAMES = (
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "elbow_pronation",
    "hip_flexion",
    "hip_adduction",
    "hip_rotation",
    "knee_flexion",
    "ankle_dorsiflexion",
    "ankle_inversion",
    "toe_extension",
)
CENTRE_JOINT_NAMES = (
    "back_flexion",
    "back_bending",
    "back_rotation",
    "neck_flexion",
    "neck_bending",
    "neck_rotation",
)


def joint_names() -> list[str]:
    """The joint table's names, in its order."""
    return list(CENTRE_JOINT_NAMES) + [f"{n}_{s}" for s in ("l", "r") for n in SIDE_JOINT_NAMES]


# Body ids table.
B_PELVIS, B_TORSO, B_HEAD, B_THIGH_L, B_THIGH_R, B_FOOT_L, B_FOOT_R = range(7)
BODY_KEYS = ("pelvis", "torso", "head", "thigh_l", "thigh_r", "foot_l", "foot_r")

#: Every body of the model (both variants), in the model's order; pushes name one of these.
#: The list is the catalogue's, so the API checks a push's body without loading the model;
#: tests/sim/test_perturbations.py holds it equal to the built model's bodies.
BODY_NAMES = PUSH_BODIES
#: A leg's bodies, per side: the extra mass of a leg is spread over them in proportion to
#: their own masses.
LEG_BODIES = ("thigh", "shank", "foot", "toes")
