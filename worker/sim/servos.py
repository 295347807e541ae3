"""The PD-servoed joints: spine and neck, arms, toes, and the legs' non-sagittal DOFs with
SIMBICON-style foot placement and heading control (main article §4; Yin et al. 2007).

Each servo's proportional part is an explicit torque, τ = k_p (θ_target − θ), added to the
joint's generalized force here; its derivative part k_d is written as the joint's damping, which
MuJoCo integrates implicitly (stable at any gain). Every function returns the running sum of
squared servo torques (the min. torque effort's servo share), adding its own to `tau2`: the
proportional part alone in model 1, the whole servo torque k_p (θ_target − θ) − k_d θ̇ when
`full` (model 2). Each also adds the servo's positive mechanical power, max(0, τ θ̇) with the
whole torque, to `pw[0]`, which model 2 charges to the metabolic effort.

The sagittal SIMBICON target of the swing thigh (`thigh_target`) is read by the reflex
controller, which servos the thigh with muscles in stance preparation.
"""

from __future__ import annotations

from numba import njit

from .layout import (
    ANKLE_INV,
    EL_FLEX,
    EL_PRON,
    HIP_ADD,
    HIP_FLEX,
    HIP_ROT,
    N_CENTRE_JOINTS,
    N_SIDE_JOINTS,
    SH_ABD,
    SH_FLEX,
    SH_ROT,
    TOE,
)
from .params import PIdx as P

#: The toe servo is a spring (kd = 0 in Table 2); this passive damping [ours] keeps the light toe
#: segment from ringing at its spring's ~9 Hz.
TOE_DAMPING = 0.5

#: From this model revision on the toe spring is passive tissue (the foot's plantar structures):
#: its torque is applied as before, but its positive power (the recoil of energy the ground
#: stored in it) is not charged as servo work, and its torque is not counted in the torque
#: effort. Revisions 2–3 charge it like an actuated servo (docs/model.md, "Revision 4").
TOE_SPRING_PASSIVE_FROM = 4

#: From this model revision on the toes' spring stiffens under the toes' load, as the foot's
#: plantar fascia does by the windlass (it wraps the metatarsal heads as the toes extend, and the
#: load on the forefoot tensions it): k = k_p,toe + k_w F_toe, with F_toe the toe box's normal
#: load and k_w such that a load on the box's centre, however large, bends the toes by less than
#: WINDLASS_ANGLE (F l / (k_p,toe + k_w F) < l / k_w). Unloaded (in swing) the toes keep Table
#: 2's 30 N·m/rad. Revisions 3–6 bend a running push-off's toes onto their 30° range
#: (docs/model.md, "Revision 7").
WINDLASS_FROM = 7
#: The angle the loaded toes tend to (rad): 20° [ours], within Table 2's 0–30° range, where a
#: runner's metatarsophalangeal joint stands at its peak moment.
WINDLASS_ANGLE = 0.349066


#: Model 2's range of the swing-thigh target (rad from vertical, + forward) [ours]: a human
#: thigh reaches about 25–35° of flexion before heel strike (Bovi et al. 2011's hip band peaks
#: at about 35°); a target far outside it saturates the hip flexors for the whole phase.
THIGH_TARGET_MIN = -0.35
THIGH_TARGET_MAX = 0.6


@njit(cache=True)
def thigh_target(model, par, d_off, v_along, target_speed):
    """SIMBICON's swing-thigh target (rad from vertical, + forward): d_off the COM's offset ahead
    of the stance ankle, v_along the COM's velocity along the heading.

    Model 1: θ_d = θ_d0 + c_d d + c_v v. Model 2: θ_d = θ_d0 + c_d d + c_v (v − ṽ) within
    [THIGH_TARGET_MIN, THIGH_TARGET_MAX]: fed back on the speed error, c_v is a balance gain (a
    step longer when too fast) rather than an offset that grows with the speed itself."""
    if model < 2:
        return par[P.hip_target_sp] + par[P.c_d_sp] * d_off + par[P.c_v_sp] * v_along
    x = par[P.hip_target_sp] + par[P.c_d_sp] * d_off + par[P.c_v_sp] * (v_along - target_speed)
    return min(max(x, THIGH_TARGET_MIN), THIGH_TARGET_MAX)


@njit(cache=True)
def _counted(tq, kd, dq, full, pw):
    """The torque counted in the torque effort; adds the servo's positive power to pw[0]."""
    if not full:  # model 1: the proportional part only, and no servo work charged
        return tq
    whole = tq - kd * dq
    p = whole * dq
    if p > 0.0:
        pw[0] += p
    return whole


@njit(cache=True)
def spine(par, qpos, qvel, qfrc, damping, qadr, dadr, full, pw, tau2):
    """Back (3 DOFs) and neck (3 DOFs) held upright: target 0."""
    for j in range(N_CENTRE_JOINTS):
        a = qadr[j]
        if a < 0:
            continue
        kp = par[P.kp_back] if j < 3 else par[P.kp_neck]
        kd = par[P.kd_back] if j < 3 else par[P.kd_neck]
        tq = -kp * qpos[a]
        qfrc[dadr[j]] += tq
        damping[dadr[j]] = kd
        c = _counted(tq, kd, qvel[dadr[j]], full, pw)
        tau2 += c * c
    return tau2


@njit(cache=True)
def toe_stiffness(kp_toe, windlass, f_toe):
    """The toes' spring stiffness (N·m/rad) under a load f_toe (N) on the toe box: k_p,toe, plus
    windlass · f_toe from WINDLASS_FROM on (`windlass` is the rollout's k_w in N·m/rad per N,
    0 before)."""
    return kp_toe + windlass * max(f_toe, 0.0)


@njit(cache=True)
def arms_and_toe(
    par, s, qpos, qvel, qfrc, damping, qadr, dadr, full, toe_passive, kp_toe, pw, tau2
):
    """Side s's arm and toe: the shoulder's flexion follows the opposite hip's (arm swing), the
    elbow holds its flexion target, the other arm DOFs and the toe hold 0; the toe's spring has
    the stiffness `kp_toe` (`toe_stiffness`). With `toe_passive` (TOE_SPRING_PASSIVE_FROM) the
    toe spring's torque and power are left out of the efforts."""
    o = 1 - s
    base = N_CENTRE_JOINTS + s * N_SIDE_JOINTS
    tgt = par[P.arm_coupling] * qpos[qadr[N_CENTRE_JOINTS + o * N_SIDE_JOINTS + HIP_FLEX]]
    for jj, target, kp, kd in (
        (SH_FLEX, tgt, par[P.kp_shoulder], par[P.kd_shoulder]),
        (SH_ABD, 0.0, par[P.kp_shoulder], par[P.kd_shoulder]),
        (SH_ROT, 0.0, par[P.kp_shoulder], par[P.kd_shoulder]),
        (EL_FLEX, par[P.elbow_target], par[P.kp_elbow], par[P.kd_elbow]),
        (EL_PRON, 0.0, par[P.kp_elbow], par[P.kd_elbow]),
        (TOE, 0.0, kp_toe, TOE_DAMPING),
    ):
        a = qadr[base + jj]
        if a < 0:
            continue
        tq = kp * (target - qpos[a])
        qfrc[dadr[base + jj]] += tq
        damping[dadr[base + jj]] = kd
        if toe_passive and jj == TOE:
            continue
        c = _counted(tq, kd, qvel[dadr[base + jj]], full, pw)
        tau2 += c * c
    return tau2


@njit(cache=True)
def hip_frontal_and_heading(
    par,
    s,
    stance_side,
    p_roll,
    p_yaw,
    d_lat,
    v_across,
    qpos,
    qvel,
    qfrc,
    damping,
    qadr,
    dadr,
    full,
    pw,
    tau2,
):
    """Side s's hip adduction and rotation and ankle inversion (the 3D model only).

    Stance: the hip's adduction levels the pelvis (its world roll p_roll), its rotation turns
    the pelvis toward the heading (p_yaw, the pelvis' yaw from the target direction, with the
    hip-turning gain a_hip). Swing: the adduction places the foot by SIMBICON's lateral feedback
    on d_lat, the COM's offset across the heading from the stance foot, and v_across, the COM's
    velocity across it; the rotation points the swing foot along the heading. The ankle's
    inversion holds 0 with the state's gains.
    """
    sgn = 1.0 if s == 0 else -1.0
    base = N_CENTRE_JOINTS + s * N_SIDE_JOINTS
    a_add = qadr[base + HIP_ADD]
    d_add = dadr[base + HIP_ADD]
    a_rot = qadr[base + HIP_ROT]
    d_rot = dadr[base + HIP_ROT]
    a_inv = qadr[base + ANKLE_INV]
    d_inv = dadr[base + ANKLE_INV]
    if stance_side:
        # the adduction levels the pelvis (explicit on its world roll; the joint's implicit
        # damping damps it), the rotation turns it toward the heading
        tq = -sgn * par[P.kp_hip_adduction_stance] * p_roll
        tr = -sgn * par[P.a_hip] * par[P.kp_hip_rotation_stance] * p_yaw
        ti = -par[P.kp_ankle_inversion_stance] * qpos[a_inv]
        kd_add = par[P.kd_hip_adduction_stance]
        kd_rot = par[P.kd_hip_rotation_stance]
        kd_inv = par[P.kd_ankle_inversion_stance]
    else:
        alpha_d = par[P.c_d_cor] * d_lat + par[P.c_v_cor] * v_across
        tq = par[P.kp_hip_adduction_swing] * (sgn * (p_roll - alpha_d) - qpos[a_add])
        # the swing foot points along the heading
        tr = par[P.kp_hip_rotation_swing] * (sgn * p_yaw - qpos[a_rot])
        ti = -par[P.kp_ankle_inversion_swing] * qpos[a_inv]
        kd_add = par[P.kd_hip_adduction_swing]
        kd_rot = par[P.kd_hip_rotation_swing]
        kd_inv = par[P.kd_ankle_inversion_swing]
    qfrc[d_add] += tq
    qfrc[d_rot] += tr
    qfrc[d_inv] += ti
    damping[d_add] = kd_add
    damping[d_rot] = kd_rot
    damping[d_inv] = kd_inv
    ca = _counted(tq, kd_add, qvel[d_add], full, pw)
    cr = _counted(tr, kd_rot, qvel[d_rot], full, pw)
    ci = _counted(ti, kd_inv, qvel[d_inv], full, pw)
    tau2 += ca * ca + cr * cr + ci * ci
    return tau2
