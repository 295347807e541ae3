"""The compiled inner loop: muscles, reflex controller, PD servos, objective and `mj_step`.

One call advances the simulation by many physics steps without returning to Python: the loop
is numba-compiled and calls MuJoCo's C `mj_step` (by its address) on the model and data that the
Python bindings own (their numpy views alias the same memory). Python only sets up a rollout,
records trajectories between chunks when asked to, and reads the accumulators at the end.

Layout: every array the loop touches is passed in once per call; scalars of the rollout's
state live in the float vector `S` at the indices named below.
"""

from __future__ import annotations

import ctypes
import os

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from . import muscles as mu
from .metabolics import muscle_rate
from .params import PIdx as P

_LIB = ctypes.CDLL(
    os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
)
#: The address of MuJoCo's C mj_step, the library the Python bindings loaded.
MJ_STEP_ADDRESS = ctypes.cast(_LIB.mj_step, ctypes.c_void_p).value


@intrinsic
def _call_step(typingctx, fn, m_addr, d_addr):
    """Call the C function at address `fn` as mj_step(m, d). An address passed as an argument,
    not a ctypes global, keeps the compiled loop cacheable on disk."""
    sig = types.void(types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


# ---------------------------------------------------------------------------------------------
# Indices into the joint address tables (qadr/dadr); -1 where the planar model lacks the DOF.
J_BACK_FLEX, J_BACK_BEND, J_BACK_ROT, J_NECK_FLEX, J_NECK_BEND, J_NECK_ROT = range(6)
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
N_JOINTS = 6 + 2 * N_SIDE_JOINTS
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
    return list(CENTRE_JOINT_NAMES) + [f"{n}_{s}" for s in ("l", "r") for n in SIDE_JOINT_NAMES]


# Body ids table.
B_PELVIS, B_TORSO, B_HEAD, B_THIGH_L, B_THIGH_R, B_FOOT_L, B_FOOT_R = range(7)
BODY_KEYS = ("pelvis", "torso", "head", "thigh_l", "thigh_r", "foot_l", "foot_r")

# Leg states.
STANCE, SWING_INIT, SWING, STANCE_PREP = 0, 1, 2, 3
STATE_NAMES = ("stance", "swing_initiation", "swing", "stance_preparation")

# Scalars in S.
(
    S_T,
    S_STEP,
    S_COMX,
    S_COMY,
    S_COMZ,
    S_VCOMX,
    S_VCOMY,
    S_HEADX,
    S_HEADY,
    S_HS_T,
    S_HS_X,
    S_HS_Y,
    S_HVMAX_X,
    S_HVMAX_Y,
    S_NEV,
    S_FLIGHT,
    S_FLIGHT_T,
    S_FLIGHT_SINCE_HS,
    S_X0,
    S_Y0,
    S_LEGT_L,
    S_LEGT_R,
    S_OFF_T_L,
    S_OFF_T_R,
    S_GRF_SUM_L,
    S_GRF_SUM_R,
    S_GRF_N,
    S_PEAK_GRF,
    S_FELL,
    S_FALL_T,
    S_DONE,
    S_HEADZ,
    S_PREV_THIGH_L,
    S_PREV_THIGH_R,
    S_PREV_PITCH,
) = range(35)
N_S = 40

# Accumulators.
(A_METAB, A_ACT2, A_TAU2, A_FALL, A_VEL, A_HEAD, A_HEADV, A_TORSO, A_FOOT, A_NEVAL) = range(10)
N_A = 12

# Constants (sizes, in the int vector `C`).
(
    C_PLANAR,
    C_NSTEPS_EVAL,
    C_NBUF,
    C_DELAY_HIP,
    C_DELAY_KNEE,
    C_DELAY_ANKLE,
    C_NEV_MAX,
    C_STOP_ON_FALL,
) = range(8)
N_C = 8

# Floats in the constant vector `F`.
(F_DT, F_BW, F_MASS, F_LEG, F_TARGET_V, F_HEADING, F_DURATION, F_BASAL, F_ALPHA_ACT) = range(9)
N_F = 10

MUSCLE_DELAY_CLASS = np.array([2, 2, 2, 1, 0, 0, 0, 0])  # per leg: 0 hip, 1 knee, 2 ankle
SOFT_LIMIT_K = 0.3 * 180.0 / np.pi  # 0.3 N·m per degree (Geyer & Herr 2010)
SOFT_LIMIT_D = 1.0  # N·m·s/rad of damping inside the violated range [ours]
CONTACT_N = 20.0  # N on a foot that counts as ground contact [ours]
POINT_N = 5.0  # N on one of heel/ball/toe that counts as a contact point [ours]
FALL_HEIGHT = 0.7
MAX_STEP_S = 1.0
#: The toe servo is a spring (kd = 0 in Table 2); this passive damping [ours] keeps the light toe
#: segment from ringing at its spring's ~9 Hz.
TOE_DAMPING = 0.5
SOFT_LIMITS = np.array(
    [
        # lower, upper (rad) for hip flexion, knee flexion, ankle dorsiflexion [ours where Geyer
        # is silent: the hip's]
        [-0.5236, 2.0944],
        [0.0, 2.618],
        [-0.698, 0.349],
    ]
)


@njit(cache=True)
def _q(d, e):
    """Q(d, ε): d² when |d| > ε, else 0 (supplement §4)."""
    if abs(d) > e:
        return d * d
    return 0.0


@njit(cache=True)
def _clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(cache=True)
def _pitch_of(xmat, b):
    """Forward lean of body b's z axis from vertical (rad, + forward)."""
    return np.arctan2(xmat[b, 2], xmat[b, 8])


@njit(cache=True)
def _roll_of(xmat, b):
    """Roll of body b about the world's +x axis (rad, + when its left side rises)."""
    return np.arctan2(-xmat[b, 5], xmat[b, 8])


@njit(cache=True)
def _yaw_of(xmat, b):
    return np.arctan2(xmat[b, 3], xmat[b, 0])


@njit(cache=True)
def _wrap(a):
    while a > np.pi:
        a -= 2 * np.pi
    while a < -np.pi:
        a += 2 * np.pi
    return a


@njit(cache=True)
def run_steps(
    step_addr,
    m_addr,
    d_addr,
    n_steps,
    qpos,
    qvel,
    qfrc,
    xpos,
    xmat,
    com,
    sensor,
    damping,
    qadr,
    dadr,
    bid,
    sadr,
    C,
    F,
    par,
    mp,
    mg,
    lce,
    act,
    exc,
    fmtu,
    fce,
    vce,
    metab,
    tau_m,
    buf_f,
    buf_l,
    buf_sig,
    leg,
    S,
    A,
    ev,
):
    """Advance up to n_steps physics steps. Returns the number of steps taken.

    Stops early when the rollout ends (duration reached, or a fall with stop_on_fall).
    """
    dt = F[F_DT]
    bw = F[F_BW]
    planar = C[C_PLANAR] == 1
    nbuf = C[C_NBUF]
    n_eval = C[C_NSTEPS_EVAL]
    heading = F[F_HEADING]
    ch = np.cos(heading)
    sh = np.sin(heading)
    total_steps = int(round(F[F_DURATION] / dt))
    taken = 0
    nm = mu.N_PER_LEG
    fs = np.empty(nm)
    ls = np.empty(nm)
    u = np.empty(nm)
    # each muscle's feedback delay in steps, looked up once per call rather than every step
    mdelay = np.empty(nm, dtype=np.int64)
    for i in range(nm):
        cls = MUSCLE_DELAY_CLASS[i]
        mdelay[i] = (
            C[C_DELAY_HIP] if cls == 0 else (C[C_DELAY_KNEE] if cls == 1 else C[C_DELAY_ANKLE])
        )
    for _ in range(n_steps):
        step = int(S[S_STEP])
        if S[S_DONE] != 0.0 or step >= total_steps:
            S[S_DONE] = 1.0
            break
        t = S[S_T]
        w = step % nbuf  # ring-buffer slot written this step

        # --- sensing (current) -------------------------------------------------------------
        comx = com[1, 0]
        comy = com[1, 1]
        comz = com[1, 2]
        if step == 0:
            vx = S[S_VCOMX]
            vy = S[S_VCOMY]
        else:
            vx = (comx - S[S_COMX]) / dt
            vy = (comy - S[S_COMY]) / dt
        S[S_COMX] = comx
        S[S_COMY] = comy
        S[S_COMZ] = comz
        S[S_VCOMX] = vx
        S[S_VCOMY] = vy
        v_along = vx * ch + vy * sh
        v_across = -vx * sh + vy * ch

        f_l = sensor[sadr[0]] + sensor[sadr[1]] + sensor[sadr[2]]
        f_r = sensor[sadr[3]] + sensor[sadr[4]] + sensor[sadr[5]]
        load_l = f_l / bw
        load_r = f_r / bw
        contact_l = f_l > CONTACT_N
        contact_r = f_r > CONTACT_N
        pts_l = 0
        pts_r = 0
        for k in range(3):
            if sensor[sadr[k]] > POINT_N:
                pts_l += 1
            if sensor[sadr[3 + k]] > POINT_N:
                pts_r += 1
        S[S_GRF_SUM_L] += f_l
        S[S_GRF_SUM_R] += f_r
        S[S_GRF_N] += 1.0

        pitch = _pitch_of(xmat, bid[B_PELVIS])  # upper-body lean, Θ
        dpitch = 0.0 if step == 0 else (pitch - S[S_PREV_PITCH]) / dt
        S[S_PREV_PITCH] = pitch

        # Delayed signals: write this step's values, read those of `delay` steps ago.
        buf_sig[0, w] = pitch
        buf_sig[1, w] = dpitch
        buf_sig[2, w] = load_l
        buf_sig[3, w] = load_r
        for s in range(2):
            base = 6 + s * N_SIDE_JOINTS
            buf_sig[4 + 2 * s, w] = qpos[qadr[base + KNEE]]
            buf_sig[5 + 2 * s, w] = qvel[dadr[base + KNEE]]
            th = _pitch_of(xmat, bid[B_THIGH_L + s])
            # thigh angle from vertical, + forward (flexion): its z axis points hip-ward.
            thigh = -th
            prev = S[S_PREV_THIGH_L + s] if step > 0 else thigh
            buf_sig[8 + 2 * s, w] = thigh
            buf_sig[9 + 2 * s, w] = (thigh - prev) / dt
            S[S_PREV_THIGH_L + s] = thigh
        r_hip = (step - C[C_DELAY_HIP]) % nbuf if step >= C[C_DELAY_HIP] else 0
        r_knee = (step - C[C_DELAY_KNEE]) % nbuf if step >= C[C_DELAY_KNEE] else 0
        pitch_d = buf_sig[0, r_hip]
        dpitch_d = buf_sig[1, r_hip]

        # --- gait state machines -----------------------------------------------------------
        heel_strike = False
        for s in range(2):
            o = 1 - s
            contact = contact_l if s == 0 else contact_r
            base = 6 + s * N_SIDE_JOINTS
            ankle_x = xpos[bid[B_FOOT_L + s], 0] * ch + xpos[bid[B_FOOT_L + s], 1] * sh
            com_along = comx * ch + comy * sh
            st = leg[s]
            t_in = t - S[S_LEGT_L + s]
            new = st
            if st == STANCE:
                other_landed = leg[2 + o] == 1  # the other leg touched down this step
                if other_landed or com_along - ankle_x > par[P.d_SI] * F[F_LEG]:
                    new = SWING_INIT
                elif not contact:
                    if t - S[S_OFF_T_L + s] > 0.02:
                        new = SWING
                else:
                    S[S_OFF_T_L + s] = t
            elif st == SWING_INIT:
                if not contact:
                    new = SWING
            elif st == SWING:
                # a touch behind the COM is a scuff of the trailing foot, not a touchdown
                if contact and t_in > 0.05 and ankle_x > com_along:
                    new = STANCE
                elif ankle_x - com_along > par[P.d_SP]:
                    new = STANCE_PREP
            elif st == STANCE_PREP and contact:
                new = STANCE
            if new != st:
                leg[s] = new
                S[S_LEGT_L + s] = t
                S[S_OFF_T_L + s] = t
                nev = int(S[S_NEV])
                if new == STANCE:
                    heel_strike = True
                    leg[2 + s] = 1
                    if nev < C[C_NEV_MAX]:
                        ev[nev, 0] = 0.0
                        ev[nev, 1] = s
                        ev[nev, 2] = t
                        ev[nev, 3] = com_along
                        ev[nev, 4] = S[S_FLIGHT_SINCE_HS]
                        S[S_NEV] = nev + 1
                elif new == SWING and nev < C[C_NEV_MAX]:
                    ev[nev, 0] = 1.0
                    ev[nev, 1] = s
                    ev[nev, 2] = t
                    ev[nev, 3] = com_along
                    ev[nev, 4] = 0.0
                    S[S_NEV] = nev + 1
            else:
                leg[2 + s] = 0
        # Flight phase: neither foot on the ground (for running's criterion).
        if not contact_l and not contact_r:
            S[S_FLIGHT_T] += dt
            if S[S_FLIGHT_T] >= 0.01:
                S[S_FLIGHT_SINCE_HS] = 1.0
        else:
            S[S_FLIGHT_T] = 0.0

        # --- muscle excitations (reflex laws, supplement/main article §4) -------------------
        load_l + load_r + 1e-6
        pd_trunk = par[P.K_trunk] * (pitch_d - par[P.theta_ref]) + par[P.D_trunk] * dpitch_d
        for s in range(2):
            o = 1 - s
            k0 = s * nm
            base = 6 + s * N_SIDE_JOINTS
            st = leg[s]
            for i in range(nm):
                k = k0 + i
                dl = mdelay[i]
                r = (step - dl) % nbuf if step >= dl else 0
                fs[i] = buf_f[k, r]
                ls[i] = buf_l[k, r]
            u[mu.SOL] = par[P.p_SOL]
            u[mu.TA] = par[P.p_TA]
            u[mu.GAS] = par[P.p_GAS]
            u[mu.VAS] = par[P.p_VAS]
            u[mu.HAM] = par[P.p_HAM]
            u[mu.RF] = par[P.p_RF]
            u[mu.GLU] = par[P.p_GLU]
            u[mu.HFL] = par[P.p_HFL]
            ta_len = par[P.G_TA] * max(0.0, ls[mu.TA] - par[P.H_TA])
            if st in (STANCE, SWING_INIT):
                load_self = buf_sig[2 + s, r_hip]
                share = _clip(load_self / (buf_sig[2, r_hip] + buf_sig[3, r_hip] + 1e-6), 0.0, 1.0)
                u[mu.SOL] += par[P.G_SOL] * fs[mu.SOL]
                u[mu.TA] += ta_len - par[P.G_SOL_TA] * fs[mu.SOL]
                u[mu.GAS] += par[P.G_GAS] * fs[mu.GAS]
                u[mu.VAS] += par[P.G_VAS] * fs[mu.VAS]
                knee_d = buf_sig[4 + 2 * s, r_knee]
                dknee_d = buf_sig[5 + 2 * s, r_knee]
                if knee_d < par[P.theta_knee_overext] and dknee_d < 0.0:
                    u[mu.VAS] -= par[P.k_knee_overext] * (par[P.theta_knee_overext] - knee_d)
                u[mu.HAM] += share * max(0.0, pd_trunk)
                u[mu.GLU] += share * max(0.0, pd_trunk)
                u[mu.HFL] += share * max(0.0, -pd_trunk)
                if st == SWING_INIT:
                    u[mu.RF] += par[P.s_RF]
                    u[mu.VAS] -= par[P.s_VAS] * buf_sig[2 + o, r_knee]
                    u[mu.GLU] -= par[P.s_GLU]
                    u[mu.HFL] += par[P.s_HFL]
            elif st == SWING:
                u[mu.TA] += ta_len
                u[mu.HAM] += par[P.G_HAM] * fs[mu.HAM]
                u[mu.GLU] += par[P.G_GLU] * fs[mu.GLU]
                u[mu.HFL] += (
                    par[P.k_lean] * (pitch_d - par[P.theta_ref])
                    + par[P.G_HFL] * max(0.0, ls[mu.HFL] - par[P.H_HFL])
                    - par[P.G_HAM_HFL] * max(0.0, ls[mu.HAM] - par[P.H_HAM_HFL])
                )
            else:  # STANCE_PREP: muscle PD on hip and knee, SIMBICON-style hip target
                u[mu.TA] += ta_len
                ox = xpos[bid[B_FOOT_L + o], 0] * ch + xpos[bid[B_FOOT_L + o], 1] * sh
                d_off = comx * ch + comy * sh - ox
                target = par[P.hip_target_sp] + par[P.c_d_sp] * d_off + par[P.c_v_sp] * v_along
                thigh = buf_sig[8 + 2 * s, r_hip]
                dthigh = buf_sig[9 + 2 * s, r_hip]
                tau_hip = par[P.K_sp] * (target - thigh) - par[P.D_sp] * dthigh
                knee_d = buf_sig[4 + 2 * s, r_knee]
                dknee_d = buf_sig[5 + 2 * s, r_knee]
                tau_knee = par[P.K_sp] * (par[P.knee_target_sp] - knee_d) - par[P.D_sp] * dknee_d
                u[mu.HFL] += max(0.0, tau_hip)
                u[mu.GLU] += max(0.0, -tau_hip)
                u[mu.HAM] += max(0.0, -tau_hip) + max(0.0, tau_knee)
                u[mu.VAS] += max(0.0, -tau_knee)
            for i in range(nm):
                exc[k0 + i] = _clip(u[i], mu.U_MIN, mu.U_MAX)

        # --- muscle dynamics and joint torques ---------------------------------------------
        for j in range(qfrc.shape[0]):
            qfrc[j] = 0.0
        alpha = F[F_ALPHA_ACT]
        for s in range(2):
            base = 6 + s * N_SIDE_JOINTS
            qh = qpos[qadr[base + HIP_FLEX]]
            qk = qpos[qadr[base + KNEE]]
            qa = qpos[qadr[base + ANKLE]]
            th = 0.0
            tk = 0.0
            ta = 0.0
            for i in range(nm):
                k = s * nm + i
                f0 = mp[k, mu.P_F0]
                lopt = mp[k, mu.P_LOPT]
                lsl = mp[k, mu.P_LSLACK]
                act[k] += (exc[k] - act[k]) * alpha
                lmtu = mu.mtu_length(mg[k], lopt, lsl, mp[k, mu.P_RHO], qh, qk, qa)
                old = lce[k]
                new_l = mu.integrate_fibre(old, lmtu, act[k], f0, lopt, lsl, dt)
                v = (new_l - old) / dt
                lce[k] = new_l
                vce[k] = v
                fse, fc = mu.mtu_forces(new_l, lmtu, act[k], f0, lopt, lsl, v)
                fmtu[k] = fse
                fce[k] = fc
                metab[k] = muscle_rate(
                    exc[k], act[k], new_l / lopt, fc, v, mp[k, mu.P_MASS], mp[k, mu.P_LAMBDA]
                )
                buf_f[k, w] = fse / f0
                buf_l[k, w] = new_l / lopt
                th -= mg[k, 0, 0] * mu.moment_arm(mg[k], 0, qh) * fse
                tk -= mg[k, 1, 0] * mu.moment_arm(mg[k], 1, qk) * fse
                ta -= mg[k, 2, 0] * mu.moment_arm(mg[k], 2, qa) * fse
            tau_m[3 * s + 0] = th
            tau_m[3 * s + 1] = tk
            tau_m[3 * s + 2] = ta
            # Soft limits (Geyer & Herr 2010): a spring beyond the limit, damped inside it.
            qs = (qh, qk, qa)
            dofs = (dadr[base + HIP_FLEX], dadr[base + KNEE], dadr[base + ANKLE])
            tq = (th, tk, ta)
            for j in range(3):
                q = qs[j]
                dq = qvel[dofs[j]]
                extra = 0.0
                if q < SOFT_LIMITS[j, 0]:
                    extra = SOFT_LIMIT_K * (SOFT_LIMITS[j, 0] - q) - SOFT_LIMIT_D * min(dq, 0.0)
                elif q > SOFT_LIMITS[j, 1]:
                    extra = -SOFT_LIMIT_K * (q - SOFT_LIMITS[j, 1]) - SOFT_LIMIT_D * max(dq, 0.0)
                qfrc[dofs[j]] += tq[j] + extra

        # --- PD servos (kp explicit here; kd as the joints' implicit damping) --------------
        tau2 = 0.0
        for j in range(6):
            a = qadr[j]
            if a < 0:
                continue
            kp = par[P.kp_back] if j < 3 else par[P.kp_neck]
            kd = par[P.kd_back] if j < 3 else par[P.kd_neck]
            tq = -kp * qpos[a]
            qfrc[dadr[j]] += tq
            damping[dadr[j]] = kd
            tau2 += tq * tq
        pel = bid[B_PELVIS]
        p_roll = _roll_of(xmat, pel)
        p_yaw = _wrap(_yaw_of(xmat, pel) - heading)
        for s in range(2):
            o = 1 - s
            base = 6 + s * N_SIDE_JOINTS
            sgn = 1.0 if s == 0 else -1.0
            stance_side = leg[s] == STANCE or leg[s] == SWING_INIT
            # arms: shoulder flexion follows the opposite hip, elbow holds its target
            tgt = par[P.arm_coupling] * qpos[qadr[6 + o * N_SIDE_JOINTS + HIP_FLEX]]
            for jj, target, kp, kd in (
                (SH_FLEX, tgt, par[P.kp_shoulder], par[P.kd_shoulder]),
                (SH_ABD, 0.0, par[P.kp_shoulder], par[P.kd_shoulder]),
                (SH_ROT, 0.0, par[P.kp_shoulder], par[P.kd_shoulder]),
                (EL_FLEX, par[P.elbow_target], par[P.kp_elbow], par[P.kd_elbow]),
                (EL_PRON, 0.0, par[P.kp_elbow], par[P.kd_elbow]),
                (TOE, 0.0, par[P.kp_toe], TOE_DAMPING),
            ):
                a = qadr[base + jj]
                if a < 0:
                    continue
                tq = kp * (target - qpos[a])
                qfrc[dadr[base + jj]] += tq
                damping[dadr[base + jj]] = kd
                tau2 += tq * tq
            if planar:
                continue
            # hip adduction: the stance hip levels the pelvis, the swing hip places the foot
            # (SIMBICON's lateral feedback on the COM's offset and velocity)
            a_add = qadr[base + HIP_ADD]
            d_add = dadr[base + HIP_ADD]
            a_rot = qadr[base + HIP_ROT]
            d_rot = dadr[base + HIP_ROT]
            a_inv = qadr[base + ANKLE_INV]
            d_inv = dadr[base + ANKLE_INV]
            if stance_side:
                # explicit on the pelvis' world roll; the joint's damping (implicit) damps it
                tq = -sgn * par[P.kp_hip_adduction_stance] * p_roll
                qfrc[d_add] += tq
                damping[d_add] = par[P.kd_hip_adduction_stance]
                # pelvis heading: the stance hip turns the pelvis toward the target direction
                tr = -sgn * par[P.a_hip] * par[P.kp_hip_rotation_stance] * p_yaw
                qfrc[d_rot] += tr
                damping[d_rot] = par[P.kd_hip_rotation_stance]
                ti = -par[P.kp_ankle_inversion_stance] * qpos[a_inv]
                qfrc[d_inv] += ti
                damping[d_inv] = par[P.kd_ankle_inversion_stance]
            else:
                ox = xpos[bid[B_FOOT_L + o], 0]
                oy = xpos[bid[B_FOOT_L + o], 1]
                d_lat = -(comx - ox) * sh + (comy - oy) * ch
                alpha_d = par[P.c_d_cor] * d_lat + par[P.c_v_cor] * v_across
                target = sgn * (p_roll - alpha_d)
                tq = par[P.kp_hip_adduction_swing] * (target - qpos[a_add])
                qfrc[d_add] += tq
                damping[d_add] = par[P.kd_hip_adduction_swing]
                target_r = sgn * p_yaw  # the swing foot points along the heading
                tr = par[P.kp_hip_rotation_swing] * (target_r - qpos[a_rot])
                qfrc[d_rot] += tr
                damping[d_rot] = par[P.kd_hip_rotation_swing]
                ti = -par[P.kp_ankle_inversion_swing] * qpos[a_inv]
                qfrc[d_inv] += ti
                damping[d_inv] = par[P.kd_ankle_inversion_swing]
            tau2 += tq * tq + tr * tr + ti * ti
        for j in range(6):
            tau2 += tau_m[j] * tau_m[j]

        # --- metabolic and effort integrals ------------------------------------------------
        e = F[F_BASAL]
        a2 = 0.0
        for k in range(mu.N_MUSCLES):
            e += metab[k]
            a2 += act[k] * act[k]
        A[A_METAB] += e * dt
        A[A_ACT2] += a2 * dt
        A[A_TAU2] += tau2 * dt

        # --- head velocity relative to the COM, for K_headv ---------------------------------
        hb = bid[B_HEAD]
        hx = xpos[hb, 0]
        hy = xpos[hb, 1]
        if step > 0:
            hvx = (hx - S[S_HEADX]) / dt - vx
            hvy = (hy - S[S_HEADY]) / dt - vy
            h_along = abs(hvx * ch + hvy * sh)
            h_across = abs(-hvx * sh + hvy * ch)
            S[S_HVMAX_X] = max(S[S_HVMAX_X], h_along)
            S[S_HVMAX_Y] = max(S[S_HVMAX_Y], h_across)
        S[S_HEADX] = hx
        S[S_HEADY] = hy

        # --- objective terms (supplement §4): every 10 ms and at each heel strike ------------
        timed = step % n_eval == 0
        if timed or heel_strike:
            A[A_NEVAL] += 1.0
            fell = comz < FALL_HEIGHT
            if fell:
                A[A_FALL] += 100.0
                if S[S_FELL] == 0.0:
                    S[S_FELL] = 1.0
                    S[S_FALL_T] = t
            hup_x = xmat[hb, 2] * ch + xmat[hb, 5] * sh
            hup_y = -xmat[hb, 2] * sh + xmat[hb, 5] * ch
            hup_z = xmat[hb, 8]
            A[A_HEAD] += 0.1 * _q(np.arctan2(hup_x, hup_z), 0.05) + 0.1 * _q(
                np.arctan2(hup_y, hup_z), 0.05
            )
            tb = bid[B_TORSO]
            tilt = np.arccos(_clip(xmat[tb, 8], -1.0, 1.0))
            A[A_TORSO] += 0.01 * _q(p_yaw, 0.05) + 0.1 * _q(tilt, 0.1)
            if contact_l and pts_l == 1:
                A[A_FOOT] += 0.001
            if contact_r and pts_r == 1:
                A[A_FOOT] += 0.001
            # A step that does not come within MAX_STEP_S counts as one [ours]: otherwise a
            # body that stands still would never pay K_vel.
            missed = t - S[S_HS_T] >= MAX_STEP_S
            if heel_strike or missed:
                dtt = t - S[S_HS_T]
                if dtt > 1e-6:
                    vxa = (comx - S[S_HS_X]) / dtt
                    vya = (comy - S[S_HS_Y]) / dtt
                    va = vxa * ch + vya * sh
                    vc = -vxa * sh + vya * ch
                    A[A_VEL] += _q(va - F[F_TARGET_V], 0.05) + _q(vc, 0.05)
                A[A_HEADV] += 0.1 * _q(S[S_HVMAX_X], 0.15 * F[F_TARGET_V]) + 0.1 * _q(
                    S[S_HVMAX_Y], 0.2
                )
                S[S_HS_T] = t
                S[S_HS_X] = comx
                S[S_HS_Y] = comy
                S[S_HVMAX_X] = 0.0
                S[S_HVMAX_Y] = 0.0
                S[S_FLIGHT_SINCE_HS] = 0.0
            if timed:
                # 10 ms box-filtered vertical GRF, for the peak in body weights
                if S[S_GRF_N] > 0 and t > 0.3:
                    pk = max(S[S_GRF_SUM_L], S[S_GRF_SUM_R]) / S[S_GRF_N] / bw
                    S[S_PEAK_GRF] = max(S[S_PEAK_GRF], pk)
                S[S_GRF_SUM_L] = 0.0
                S[S_GRF_SUM_R] = 0.0
                S[S_GRF_N] = 0.0
            if fell and C[C_STOP_ON_FALL] == 1:
                # the remaining timed evaluations would each pay K_fall: add them now
                remaining = (total_steps - 1) // n_eval - step // n_eval
                A[A_FALL] += 100.0 * remaining
                S[S_DONE] = 1.0
                taken += 1
                break

        _call_step(step_addr, m_addr, d_addr)
        S[S_STEP] = step + 1
        S[S_T] = (step + 1) * dt
        taken += 1
    return taken
