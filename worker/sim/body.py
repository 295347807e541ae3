"""The humanoid body, built in code with MuJoCo's MjSpec.

15 rigid bodies and 36 degrees of freedom (the supplement's Table 2), segment masses, centres of
mass and radii of gyration from de Leva (1996, J Biomech 29:1223, male table), the supplement's
heel/ball/toe contact geometry, and a planar (sagittal) variant from the same builder.

Conventions: z up, x forward, y to the left. Every hinge's axis is chosen so that its positive
direction is the same anatomical motion on both sides (flexion, adduction, internal rotation,
dorsiflexion, inversion, toe extension), which is how the joint table's "mirror for right" is
honoured. All joint angles are 0 in upright standing with the feet flat.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

# de Leva (1996), male: mass fraction, segment length (m, for a 1.741 m stature), CoM position
# from the proximal (upper) end as a fraction of length, radii of gyration (sagittal, transverse,
# longitudinal) as fractions of length.
DE_LEVA_STATURE = 1.741
DE_LEVA = {
    "head": (0.0694, 0.2033, 0.5976, (0.362, 0.376, 0.312)),  # vertex -> cervicale
    "upper_trunk": (0.1596, 0.2421, 0.5066, (0.505, 0.320, 0.465)),
    "middle_trunk": (0.1633, 0.2155, 0.4502, (0.482, 0.383, 0.468)),
    "lower_trunk": (0.1117, 0.1457, 0.6115, (0.615, 0.551, 0.587)),
    "upper_arm": (0.0271, 0.2817, 0.5772, (0.285, 0.269, 0.158)),
    "forearm": (0.0162, 0.2689, 0.4574, (0.276, 0.265, 0.121)),
    "hand": (0.0061, 0.0862, 0.7900, (0.628, 0.513, 0.401)),
    "thigh": (0.1416, 0.4222, 0.4095, (0.329, 0.329, 0.149)),
    "shank": (0.0433, 0.4340, 0.4459, (0.255, 0.249, 0.103)),
    "foot": (0.0137, 0.2581, 0.4415, (0.257, 0.245, 0.124)),
}
#: Floor to ankle joint centre for the de Leva stature [ours]: gives the 0.93 m leg of Table 1.
ANKLE_HEIGHT = 0.068
#: Share of the foot's mass carried by the toe segment [ours].
TOE_MASS_FRACTION = 0.15
#: Half the distance between the hip joint centres, and between the shoulder joint centres,
#: for the de Leva stature [ours, typical adult male values].
HIP_HALF_WIDTH = 0.088
SHOULDER_HALF_WIDTH = 0.185

# Supplement, "Body Model": contact geometry relative to the foot's centre of mass (m).
HEEL_RADIUS = 0.034023
CONTACT_WIDTH = 0.08
HEEL_OFFSET = np.array([-0.0586847, 0.0, 0.005])
BALL_OFFSET = np.array([0.064702, 0.0, -0.005])
TOE_BOX = np.array([0.047432, 0.08, 0.025])  # full size
FRICTION = 1.0  # [ours]: the paper's ODE contact parameters are not available
#: Passive viscous damping of the muscle-driven joints (N·m·s/rad) [ours]: the tissues' own
#: damping, which the muscle model lacks. Without it the light foot snaps into plantarflexion
#: early in swing (tendon recoil on a nearly undamped segment) and the toe catches the floor.
PASSIVE_DAMPING = {"hip_flexion": 1.0, "knee_flexion": 1.0, "ankle_dorsiflexion": 3.0}

SIDES = ("l", "r")


@dataclass(frozen=True)
class JointSpec:
    """One hinge DOF of the joint table: limits in degrees, PD gains (kp N·m/rad, kd N·m·s/rad)."""

    name: str
    body: str
    axis: tuple[float, float, float]
    lower_deg: float
    upper_deg: float
    kp: float
    kd: float
    sagittal: bool


def _side_axis(axis: tuple[float, float, float], side: str, mirror: bool):
    if side == "r" and mirror:
        return (-axis[0], axis[1], -axis[2])
    return axis


def joint_table() -> list[JointSpec]:
    """The hinge DOFs of the supplement's Table 2 (the root's 6 come from a free joint)."""
    j = [
        JointSpec("back_flexion", "torso", (0, 1, 0), -5, 10, 300, 30, True),
        JointSpec("back_bending", "torso", (1, 0, 0), -5, 5, 300, 30, False),
        JointSpec("back_rotation", "torso", (0, 0, 1), -15, 15, 300, 30, False),
        JointSpec("neck_flexion", "head", (0, 1, 0), -80, 50, 100, 10, True),
        JointSpec("neck_bending", "head", (1, 0, 0), -60, 60, 100, 10, False),
        JointSpec("neck_rotation", "head", (0, 0, 1), -80, 80, 100, 10, False),
    ]
    for s in SIDES:
        # Positive: flexion (forward), abduction-free conventions mirrored per side.
        j += [
            JointSpec(f"shoulder_flexion_{s}", f"upper_arm_{s}", (0, -1, 0), -80, 160, 30, 3, True),
            JointSpec(
                f"shoulder_abduction_{s}",
                f"upper_arm_{s}",
                _side_axis((1, 0, 0), s, True),
                -90,
                90,
                30,
                3,
                False,
            ),
            JointSpec(
                f"shoulder_rotation_{s}",
                f"upper_arm_{s}",
                _side_axis((0, 0, -1), s, True),
                -20,
                20,
                30,
                3,
                False,
            ),
            JointSpec(f"elbow_flexion_{s}", f"forearm_{s}", (0, -1, 0), 0, 120, 30, 3, True),
            JointSpec(
                f"elbow_pronation_{s}",
                f"forearm_{s}",
                _side_axis((0, 0, -1), s, True),
                -40,
                90,
                30,
                3,
                False,
            ),
            JointSpec(f"hip_flexion_{s}", f"thigh_{s}", (0, -1, 0), -60, 165, 0, 0, True),
            JointSpec(
                f"hip_adduction_{s}",
                f"thigh_{s}",
                _side_axis((-1, 0, 0), s, True),
                -120,
                20,
                1000,
                100,
                False,
            ),
            JointSpec(
                f"hip_rotation_{s}",
                f"thigh_{s}",
                _side_axis((0, 0, -1), s, True),
                -20,
                20,
                1000,
                100,
                False,
            ),
            JointSpec(f"knee_flexion_{s}", f"shank_{s}", (0, 1, 0), -10, 165, 0, 0, True),
            JointSpec(f"ankle_dorsiflexion_{s}", f"foot_{s}", (0, -1, 0), -50, 30, 0, 0, True),
            JointSpec(
                f"ankle_inversion_{s}",
                f"foot_{s}",
                _side_axis((-1, 0, 0), s, True),
                -2,
                35,
                30,
                3,
                False,
            ),
            JointSpec(f"toe_extension_{s}", f"toes_{s}", (0, -1, 0), 0, 30, 30, 0, True),
        ]
    return j


@dataclass(frozen=True)
class Segment:
    mass: float
    com: np.ndarray  # in the body frame
    inertia: np.ndarray  # diagonal, about the CoM


@dataclass(frozen=True)
class Anthropometry:
    stature: float
    mass: float
    scale: float  # lengths relative to de Leva's stature
    segments: dict[str, Segment]
    lengths: dict[str, float]

    @property
    def leg_length(self) -> float:
        """Hip joint centre to the floor in upright standing."""
        return self.lengths["thigh"] + self.lengths["shank"] + self.lengths["ankle_height"]


def _segment(mass_total: float, key: str, k: float, down: bool = True) -> tuple[Segment, float]:
    frac, length, com_frac, radii = DE_LEVA[key]
    L = length * k
    m = frac * mass_total
    z = -com_frac * L if down else (1 - com_frac) * L
    inertia = m * (np.array(radii) * L) ** 2
    return Segment(m, np.array([0.0, 0.0, z]), inertia), L


def anthropometry(stature: float = 1.75, mass: float = 72.0) -> Anthropometry:
    """Segment masses, CoMs and inertias for a person of this stature and mass (de Leva 1996)."""
    if not 1.0 <= stature <= 2.3:
        raise ValueError(f"stature: {stature} m is outside 1.0–2.3 m")
    if not 30.0 <= mass <= 200.0:
        raise ValueError(f"mass: {mass} kg is outside 30–200 kg")
    k = stature / DE_LEVA_STATURE
    seg: dict[str, Segment] = {}
    lengths: dict[str, float] = {}

    # Pelvis (lower trunk): its frame sits midway between the hip joint centres; the CoM lies
    # (1 - 0.6115) of its length above them.
    pelvis, Lp = _segment(mass, "lower_trunk", k, down=False)
    seg["pelvis"], lengths["pelvis"] = pelvis, Lp

    # Torso (upper + middle trunk), frame at the omphalion (top of the pelvis).
    up, Lu = _segment(mass, "upper_trunk", k)
    mid, Lm = _segment(mass, "middle_trunk", k)
    z_mid = Lm * (1 - DE_LEVA["middle_trunk"][2])
    z_up = Lm + Lu * (1 - DE_LEVA["upper_trunk"][2])
    seg["torso"] = _combine([(up, z_up), (mid, z_mid)])
    lengths["torso"] = Lu + Lm

    head, Lh = _segment(mass, "head", k, down=False)
    seg["head"], lengths["head"] = head, Lh

    ua, Lua = _segment(mass, "upper_arm", k)
    seg["upper_arm"], lengths["upper_arm"] = ua, Lua
    fa, Lfa = _segment(mass, "forearm", k)
    hand, Lha = _segment(mass, "hand", k)
    seg["forearm"] = _combine([(fa, fa.com[2]), (hand, -(Lfa + DE_LEVA["hand"][2] * Lha))])
    lengths["forearm"] = Lfa + Lha

    th, Lth = _segment(mass, "thigh", k)
    seg["thigh"], lengths["thigh"] = th, Lth
    sh, Lsh = _segment(mass, "shank", k)
    seg["shank"], lengths["shank"] = sh, Lsh

    frac, Lf, _, radii = DE_LEVA["foot"]
    m_foot = frac * mass
    Lf *= k
    lengths["foot"] = Lf
    lengths["ankle_height"] = ANKLE_HEIGHT * k
    inertia = m_foot * (np.array([radii[2], radii[1], radii[0]]) * Lf) ** 2  # long axis along x
    seg["foot"] = Segment(m_foot * (1 - TOE_MASS_FRACTION), np.zeros(3), inertia * 0.85)
    seg["toes"] = Segment(m_foot * TOE_MASS_FRACTION, np.zeros(3), inertia * 0.02)
    lengths["hip_half_width"] = HIP_HALF_WIDTH * k
    lengths["shoulder_half_width"] = SHOULDER_HALF_WIDTH * k
    return Anthropometry(stature, mass, k, seg, lengths)


def _combine(parts: list[tuple[Segment, float]]) -> Segment:
    """Lump segments lying along z (each at height z of its CoM) into one rigid segment."""
    m = sum(p.mass for p, _ in parts)
    z = sum(p.mass * zc for p, zc in parts) / m
    inertia = np.zeros(3)
    for p, zc in parts:
        d = zc - z
        inertia += p.inertia + p.mass * np.array([d * d, d * d, 0.0])
    return Segment(m, np.array([0.0, 0.0, z]), inertia)


def _foot_contact_points() -> tuple[np.ndarray, np.ndarray, float]:
    """Heel and ball centres relative to the foot CoM, levelled so the foot is flat at 0 [ours].

    The supplement gives the heel 1 cm above the ball in the foot's frame; we rotate both about
    the lateral axis so their lowest points lie at the same height in the zero pose.
    """
    d = BALL_OFFSET - HEEL_OFFSET
    tilt = np.arctan2(-d[2], d[0])  # rotation that brings the ball up to the heel's height
    c, s = np.cos(tilt), np.sin(tilt)
    rot = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    return rot @ HEEL_OFFSET, rot @ BALL_OFFSET, float(tilt)


#: From this model revision on (docs/model.md, "Model revisions") the toes' hinge, the
#: metatarsophalangeal joint, lies on the ball cylinder's axis, as a person's lies above the
#: metatarsal heads: a heel that rises rolls the foot about the ball, which stays on the ground
#: with the toes. Before it the hinge sat at the ball's front edge, so the ball lifted as soon as
#: the heel did and the foot stood on its toe box alone.
TOE_HINGE_AT_BALL_FROM = 3


def geometry_revision(model: int) -> int:
    """The first model revision with the same geometry as ``model`` (revisions 1 and 2 share
    theirs), so that compiled models are shared between revisions that do not differ."""
    return TOE_HINGE_AT_BALL_FROM if model >= TOE_HINGE_AT_BALL_FROM else 1


#: The parts of each foot that touch the ground, in the order of their geoms (and contacts).
FOOT_PARTS = ("heel", "ball", "toe")
#: MuJoCo pipeline stages the rollout does without (docs/model.md, "Speed"): constraint islands
#: (the body is one tree, so every contact joins one island, and finding it costs 5 % of a step).
#: Turning it off leaves every result bit for bit as it was.
PHYSICS_DISABLED = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)


def add_foot_pairs(spec: mujoco.MjSpec, ground: str) -> None:
    """Collide only what can touch: each foot's heel, ball and toe box with the ground, as
    explicit contact pairs, and no geom in MuJoCo's broad phase (every contype and conaffinity
    0). The fall check reads the centre of mass's height, so nothing else needs to collide.

    Each pair carries what MuJoCo's mixing of the two geoms gave the dynamic contacts before
    (condim 3, the larger friction of each kind, default solref/solimp, no margin), and the
    pairs are listed in the order the broad phase found them (ground first, then the geoms by
    id), so the contacts, and every rollout, are bit for bit those of the filtered broad phase
    at a fraction of its cost.
    """
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    for s in SIDES:
        for part in FOOT_PARTS:
            spec.add_pair(
                geomname1=ground,
                geomname2=f"{part}_{s}",
                condim=3,
                friction=[FRICTION, FRICTION, 0.005, 0.0001, 0.0001],
                margin=0.0,
                gap=0.0,
            )


def broad_phase_collisions(spec: mujoco.MjSpec, ground: str = "floor") -> None:
    """The collisions as they were before `add_foot_pairs`: no explicit pairs; the foot geoms
    (contype 2) found against the ground (conaffinity 2) by MuJoCo's broad phase, every other
    geom filtered out. Not used by the model: bench.sim_speed times it, and
    tests/sim/test_collisions.py holds the pairs to its contacts bit for bit."""
    for pair in list(spec.pairs):
        spec.delete(pair)
    feet = {f"{p}_{s}" for p in FOOT_PARTS for s in SIDES}
    for g in spec.geoms:
        if g.name in feet:
            g.contype, g.conaffinity = 2, 0
        elif g.name == ground:
            g.contype, g.conaffinity = 0, 2


def build_spec(
    stature: float = 1.75, mass: float = 72.0, planar: bool = False, model: int = 1
) -> mujoco.MjSpec:
    """The whole model as an MjSpec: bodies, joints, contact geometry, touch sensors, with the
    geometry of model revision ``model``."""
    toe_hinge_at_ball = model >= TOE_HINGE_AT_BALL_FROM
    a = anthropometry(stature, mass)
    L = a.lengths
    spec = mujoco.MjSpec()
    spec.modelname = "gaitlab_planar" if planar else "gaitlab_3d"
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.iterations = 20
    spec.option.ls_iterations = 10
    spec.option.disableflags |= PHYSICS_DISABLED

    world = spec.worldbody
    floor = world.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [200.0, 20.0, 0.1]
    floor.friction = [FRICTION, 0.005, 0.0001]
    floor.rgba = [0.85, 0.87, 0.9, 1]

    table = {jt.name: jt for jt in joint_table()}
    seg = a.segments

    def body(parent, name: str, pos, key: str):
        b = parent.add_body()
        b.name = name
        b.pos = list(pos)
        s = seg[key]
        b.mass = s.mass
        b.ipos = list(s.com)
        b.inertia = list(np.maximum(s.inertia, 1e-5))
        b.explicitinertial = True
        return b

    def visual(b, fromto, radius, rgba=(0.55, 0.6, 0.7, 1)):
        g = b.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = list(fromto)
        g.size = [radius, 0, 0]
        g.contype = 0
        g.conaffinity = 0
        g.group = 1
        g.rgba = list(rgba)
        g.mass = 0
        return g

    def hinge(b, name: str):
        if planar and not table[name].sagittal:
            return None
        jt = table[name]
        j = b.add_joint()
        j.name = name
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = list(jt.axis)
        j.range = [np.deg2rad(jt.lower_deg), np.deg2rad(jt.upper_deg)]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.armature = 0.01
        j.damping = [PASSIVE_DAMPING.get(name.rsplit("_", 1)[0], 0.0), 0.0, 0.0]
        return j

    z_hip = a.leg_length
    pelvis = body(world, "pelvis", (0, 0, z_hip), "pelvis")
    if planar:
        for nm, typ, axis in (
            ("root_x", mujoco.mjtJoint.mjJNT_SLIDE, (1, 0, 0)),
            ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, (0, 0, 1)),
            ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, (0, 1, 0)),
        ):
            j = pelvis.add_joint()
            j.name, j.type, j.axis = nm, typ, list(axis)
    else:
        fj = pelvis.add_freejoint()
        fj.name = "root"
    visual(pelvis, (0, -L["hip_half_width"], 0, 0, L["hip_half_width"], 0), 0.07)
    visual(pelvis, (0, 0, 0, 0, 0, L["pelvis"]), 0.08)

    torso = body(pelvis, "torso", (0, 0, L["pelvis"]), "torso")
    for n in ("back_flexion", "back_bending", "back_rotation"):
        hinge(torso, n)
    visual(torso, (0, 0, 0.03, 0, 0, L["torso"] - 0.05), 0.11)
    visual(
        torso,
        (
            0,
            -L["shoulder_half_width"],
            L["torso"] - 0.05,
            0,
            L["shoulder_half_width"],
            L["torso"] - 0.05,
        ),
        0.05,
    )

    head = body(torso, "head", (0, 0, L["torso"]), "head")
    for n in ("neck_flexion", "neck_bending", "neck_rotation"):
        hinge(head, n)
    visual(head, (0, 0, 0.02, 0, 0, 0.05), 0.045)
    hg = head.add_geom()
    hg.type = mujoco.mjtGeom.mjGEOM_SPHERE
    hg.pos = [0.01, 0, L["head"] * 0.55]
    hg.size = [0.1 * a.scale, 0, 0]
    hg.contype = hg.conaffinity = 0
    hg.group = 1
    hg.rgba = [0.55, 0.6, 0.7, 1]

    heel, ball, _ = _foot_contact_points()
    for s, sign in (("l", 1.0), ("r", -1.0)):
        ua = body(
            torso,
            f"upper_arm_{s}",
            (0, sign * L["shoulder_half_width"], L["torso"] - 0.05),
            "upper_arm",
        )
        for n in ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation"):
            hinge(ua, f"{n}_{s}")
        visual(ua, (0, 0, 0, 0, 0, -L["upper_arm"]), 0.04)
        fa = body(ua, f"forearm_{s}", (0, 0, -L["upper_arm"]), "forearm")
        for n in ("elbow_flexion", "elbow_pronation"):
            hinge(fa, f"{n}_{s}")
        visual(fa, (0, 0, 0, 0, 0, -L["forearm"]), 0.035)

        th = body(pelvis, f"thigh_{s}", (0, sign * L["hip_half_width"], 0), "thigh")
        for n in ("hip_flexion", "hip_adduction", "hip_rotation"):
            hinge(th, f"{n}_{s}")
        visual(th, (0, 0, 0, 0, 0, -L["thigh"]), 0.06)
        sh = body(th, f"shank_{s}", (0, 0, -L["thigh"]), "shank")
        hinge(sh, f"knee_flexion_{s}")
        visual(sh, (0, 0, 0, 0, 0, -L["shank"]), 0.045)

        # Foot frame at the ankle joint; its CoM sits so that heel and ball touch the floor.
        ft_com = np.array([0.045 * a.scale, 0.0, 0.0])
        ft_com[2] = -L["ankle_height"] + HEEL_RADIUS - heel[2]
        ft = body(sh, f"foot_{s}", (0, 0, -L["shank"]), "foot")
        ft.ipos = list(ft_com)
        for n in ("ankle_dorsiflexion", "ankle_inversion"):
            hinge(ft, f"{n}_{s}")
        for part, c in (("heel", heel), ("ball", ball)):
            g = ft.add_geom()
            g.name = f"{part}_{s}"
            g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            p = ft_com + c
            g.fromto = [p[0], -CONTACT_WIDTH / 2, p[2], p[0], CONTACT_WIDTH / 2, p[2]]
            g.size = [HEEL_RADIUS, 0, 0]
            g.friction = [FRICTION, 0.005, 0.0001]
            g.rgba = [0.35, 0.4, 0.5, 1]
            g.condim = 3
            site = ft.add_site()
            site.name = f"{part}_{s}"
            site.type = mujoco.mjtGeom.mjGEOM_BOX
            site.pos = list(p)
            site.size = [HEEL_RADIUS + 0.01, CONTACT_WIDTH / 2 + 0.01, HEEL_RADIUS + 0.01]
            sens = spec.add_sensor()
            sens.name = f"touch_{part}_{s}"
            sens.type = mujoco.mjtSensor.mjSENS_TOUCH
            sens.objtype = mujoco.mjtObj.mjOBJ_SITE
            sens.objname = f"{part}_{s}"
        visual(ft, (ft_com + heel).tolist() + (ft_com + ball).tolist(), 0.03)

        # Toes: a box whose bottom rests on the floor from the ball's front edge forward, hinged
        # at that edge (revisions 1, 2) or on the ball's axis (TOE_HINGE_AT_BALL_FROM on).
        hinge_back = HEEL_RADIUS if toe_hinge_at_ball else 0.0
        toe_joint = ft_com + ball + np.array([HEEL_RADIUS - hinge_back, 0, 0])
        tb = body(ft, f"toes_{s}", toe_joint, "toes")
        box_c = np.array([TOE_BOX[0] / 2 + hinge_back, 0, 0.0])
        box_c[2] = (ft_com + ball)[2] - HEEL_RADIUS + TOE_BOX[2] / 2 - toe_joint[2]
        tb.ipos = list(box_c)
        hinge(tb, f"toe_extension_{s}")
        g = tb.add_geom()
        g.name = f"toe_{s}"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.pos = list(box_c)
        g.size = list(TOE_BOX / 2)
        g.friction = [FRICTION, 0.005, 0.0001]
        g.rgba = [0.35, 0.4, 0.5, 1]
        site = tb.add_site()
        site.name = f"toe_{s}"
        site.type = mujoco.mjtGeom.mjGEOM_BOX
        site.pos = list(box_c)
        site.size = list(TOE_BOX / 2 + 0.01)
        sens = spec.add_sensor()
        sens.name = f"touch_toe_{s}"
        sens.type = mujoco.mjtSensor.mjSENS_TOUCH
        sens.objtype = mujoco.mjtObj.mjOBJ_SITE
        sens.objname = f"toe_{s}"

    add_foot_pairs(spec, "floor")
    light = world.add_light()
    light.pos = [0, -2, 3]
    light.dir = [0, 0.5, -1]
    return spec


def build_model(
    stature: float = 1.75, mass: float = 72.0, planar: bool = False, model: int = 1
) -> mujoco.MjModel:
    """The compiled model of revision ``model`` (cached per process: compiling takes
    milliseconds, not nothing)."""
    return _compiled(stature, mass, planar, geometry_revision(model))


@cache
def _compiled(stature: float, mass: float, planar: bool, geometry: int) -> mujoco.MjModel:
    return build_spec(stature, mass, planar, geometry).compile()


#: The uneven ground's height field (docs/model.md, "Perturbations"): a grid of TERRAIN_CELL m
#: over x in [-TERRAIN_BEHIND, TERRAIN_AHEAD] and |y| <= TERRAIN_HALF_WIDTH of the start, along
#: the heading; heights within ±TERRAIN_RANGE / 2 of the floor level.
TERRAIN_CELL = 0.05
TERRAIN_BEHIND = 2.0
TERRAIN_AHEAD = 68.0
TERRAIN_HALF_WIDTH = 3.0
TERRAIN_RANGE = 0.2


def terrain_grid() -> tuple[int, int]:
    """(rows along y, columns along x) of the height field."""
    nrow = int(round(2 * TERRAIN_HALF_WIDTH / TERRAIN_CELL)) + 1
    ncol = int(round((TERRAIN_AHEAD + TERRAIN_BEHIND) / TERRAIN_CELL)) + 1
    return nrow, ncol


def build_terrain_model(
    stature: float = 1.75, mass: float = 72.0, planar: bool = False, model: int = 1
) -> mujoco.MjModel:
    """The model of revision ``model`` on uneven ground (cached like `build_model`)."""
    return _terrain_compiled(stature, mass, planar, geometry_revision(model))


@cache
def _terrain_compiled(stature: float, mass: float, planar: bool, geometry: int) -> mujoco.MjModel:
    """The model on uneven ground: a height-field geom (named "terrain") takes the floor's
    place; the rollout writes its heights and turns it to the heading. The plane stays in the
    model but touches nothing."""
    spec = build_spec(stature, mass, planar, geometry)
    nrow, ncol = terrain_grid()
    half_x = (TERRAIN_AHEAD + TERRAIN_BEHIND) / 2
    spec.add_hfield(
        name="terrain",
        size=[half_x, TERRAIN_HALF_WIDTH, TERRAIN_RANGE, 0.1],
        nrow=nrow,
        ncol=ncol,
        userdata=[0.5] * (nrow * ncol),  # the rollout writes the heights (hfield_data)
    )
    floor = next(g for g in spec.worldbody.geoms if g.name == "floor")
    g = spec.worldbody.add_geom()
    g.name = "terrain"
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = "terrain"
    g.pos = [half_x - TERRAIN_BEHIND, 0.0, -TERRAIN_RANGE / 2]
    g.friction = list(floor.friction)
    g.contype = g.conaffinity = 0
    for pair in spec.pairs:  # the feet stand on the height field instead of the plane
        pair.geomname1 = "terrain"
    return spec.compile()


def export_mjcf(
    stature: float = 1.75, mass: float = 72.0, planar: bool = False, model: int = 1
) -> str:
    """The compiled model of revision ``model`` as MJCF text, for users who want it outside
    gaitlab."""
    spec = build_spec(stature, mass, planar, model)
    spec.compile()
    return spec.to_xml()
