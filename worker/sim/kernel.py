"""The compiled inner loop: one physics step, read like the supplement.

sense → delay → gait states → reflexes → muscles → joint stops → servos → effort → objective →
`mj_step`. The science lives in its own compiled modules (`reflexes.py`, `muscles.py`,
`metabolics.py`, `stops.py`, `servos.py`, `objective.py`); this loop moves the signals between
them. One call advances the simulation by many physics steps without returning to Python: it
calls MuJoCo's C `mj_step` (by its address) on the model and data that the Python bindings own
(their numpy views alias the same memory). Python only sets up a rollout, records trajectories
between chunks when asked to, and reads the accumulators at the end.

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

from catalogue.world import SLOPE_TRANSITION_M

from . import muscles as mu
from . import noise as rnd
from . import objective as obj
from . import reflexes as rx
from . import servos
from .layout import (  # noqa: F401  (re-exported: the rollout reads the layout from here)
    ANKLE,
    ANKLE_INV,
    B_FOOT_L,
    B_FOOT_R,
    B_HEAD,
    B_PELVIS,
    B_THIGH_L,
    B_THIGH_R,
    B_TORSO,
    BODY_KEYS,
    CENTRE_JOINT_NAMES,
    EL_FLEX,
    EL_PRON,
    HIP_ADD,
    HIP_FLEX,
    HIP_ROT,
    J_BACK_BEND,
    J_BACK_FLEX,
    J_BACK_ROT,
    J_NECK_BEND,
    J_NECK_FLEX,
    J_NECK_ROT,
    KNEE,
    N_CENTRE_JOINTS,
    N_JOINTS,
    N_SIDE_JOINTS,
    SH_ABD,
    SH_FLEX,
    SH_ROT,
    SIDE_JOINT_NAMES,
    TOE,
    joint_names,
)
from .metabolics import SERVO_WORK_EFFICIENCY
from .metabolics import rate as metabolic_rate
from .objective import (  # noqa: F401  (re-exported)
    A_ACT2,
    A_FALL,
    A_FOOT,
    A_HEAD,
    A_HEADV,
    A_METAB,
    A_NEVAL,
    A_TAU2,
    A_TORSO,
    A_VEL,
    FALL_HEIGHT,
    MAX_STEP_S,
    N_A,
)
from .params import PIdx as P
from .reflexes import STANCE, STANCE_PREP, STATE_NAMES, SWING, SWING_INIT  # noqa: F401
from .stops import SOFT_LIMIT_D, SOFT_LIMIT_K, SOFT_LIMITS, joint_stop  # noqa: F401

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
    C_MODEL,
) = range(9)
N_C = 9

# Floats in the constant vector `F`.
(
    F_DT,
    F_BW,
    F_MASS,
    F_LEG,
    F_TARGET_V,
    F_HEADING,
    F_DURATION,
    F_BASAL,
    F_ALPHA_ACT,
    F_SENSOR_NOISE,
    F_MOTOR_NOISE,
    F_SLOPE_RAD,
    F_SLOPE_FROM,
    F_GRAVITY,
    F_WINDLASS,
) = range(15)
N_F = 15

# Columns of the push table (one row a push, in world coordinates; steps, not seconds).
PUSH_STEP0, PUSH_STEP1, PUSH_BODY, PUSH_FX, PUSH_FY, PUSH_FZ = range(6)
N_PUSH_COLS = 6
#: Sensor noise on an angular velocity is this many times the SD on an angle (a velocity
#: signal is about an order of magnitude larger in rad/s than an angle in rad).
VELOCITY_NOISE_GAIN = 10.0

# Delayed signals in the ring buffer `buf_sig` (rows).
(
    SIG_PITCH,
    SIG_DPITCH,
    SIG_LOAD_L,
    SIG_LOAD_R,
    SIG_KNEE_L,
    SIG_DKNEE_L,
    SIG_KNEE_R,
    SIG_DKNEE_R,
    SIG_THIGH_L,
    SIG_DTHIGH_L,
    SIG_THIGH_R,
    SIG_DTHIGH_R,
) = range(12)
N_SIG = 12

MUSCLE_DELAY_CLASS = np.array([2, 2, 2, 1, 0, 0, 0, 0])  # per leg: 0 hip, 1 knee, 2 ankle
CONTACT_N = 20.0  # N on a foot that counts as ground contact [ours]
POINT_N = 5.0  # N on one of heel/ball/toe that counts as a contact point [ours]
#: From this model revision on, the trunk's and the thighs' lean the reflexes read, and the head
#: pitch and torso tilt the objective charges, are measured from gravity's vertical (a
#: vestibular sense), not the ground's normal: the same on level ground, tilted on a slope.
VESTIBULAR_FROM = 6


@njit(cache=True)
def pitch_of(xmat, b, ch, sh):
    """Forward lean of body b's z axis from vertical (rad, + forward), in the vertical plane
    of the heading (ch, sh) = (cos, sin) of it: at heading 0 the world's x–z plane."""
    return np.arctan2(xmat[b, 2] * ch + xmat[b, 5] * sh, xmat[b, 8])


@njit(cache=True)
def roll_of(xmat, b, ch, sh):
    """Roll of body b about the heading's forward axis (rad, + when its left side rises): its
    z axis' lean to the heading's right, (sin, −cos) · (x, y); at heading 0 the world's +x."""
    return np.arctan2(xmat[b, 2] * sh - xmat[b, 5] * ch, xmat[b, 8])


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
def slope_angle(ahead, slope_rad):
    """The ground's slope [rad] `ahead` metres beyond where a slope starts: level before it,
    turning linearly to `slope_rad` over SLOPE_TRANSITION_M, then the slope."""
    if ahead <= 0.0:
        return 0.0
    if ahead >= SLOPE_TRANSITION_M:
        return slope_rad
    return slope_rad * ahead / SLOPE_TRANSITION_M


@njit(cache=True)
def tilt_gravity(angle, ch, sh, g, out):
    """Write into `out` gravity of magnitude `g` on a slope of `angle` [rad] (uphill +) along
    the heading (ch, sh): the floor kept level, gravity rotated about the heading's lateral
    axis so that it pulls back (down the slope) when walking uphill."""
    back = -g * np.sin(angle)
    out[0] = back * ch
    out[1] = back * sh
    out[2] = -g * np.cos(angle)


@njit(cache=True)
def _clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(cache=True)
def _delayed(step, delay, nbuf):
    """The ring-buffer slot holding the value of `delay` steps ago (the first before that)."""
    return (step - delay) % nbuf if step >= delay else 0


@njit(cache=True)
def _log_event(ev, S, C, kind, side, t, x, flag):
    nev = int(S[S_NEV])
    if nev < C[C_NEV_MAX]:
        ev[nev, 0] = kind
        ev[nev, 1] = side
        ev[nev, 2] = t
        ev[nev, 3] = x
        ev[nev, 4] = flag
        S[S_NEV] = nev + 1


@njit(cache=True)
def run_steps(
    step_addr,
    m_addr,
    d_addr,
    n_steps,
    qpos,
    qvel,
    qfrc,
    xfrc,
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
    push,
    rng,
    grav,
):
    """Advance up to n_steps physics steps. Returns the number of steps taken.

    Stops early when the rollout ends (duration reached, or a fall with stop_on_fall).
    `push` is the push table (rows: first step, end step, body id, world force); `rng` the
    noise generator's state (noise.py); `grav` the model's gravity (its `opt.gravity`), which
    a slope that starts ahead of the walker turns as the centre of mass walks onto it.
    """
    dt = F[F_DT]
    bw = F[F_BW]
    model = C[C_MODEL]
    full_servo = model >= 2
    toe_passive = model >= servos.TOE_SPRING_PASSIVE_FROM
    planar = C[C_PLANAR] == 1
    nbuf = C[C_NBUF]
    n_eval = C[C_NSTEPS_EVAL]
    heading = F[F_HEADING]
    ch = np.cos(heading)
    sh = np.sin(heading)
    total_steps = int(round(F[F_DURATION] / dt))
    # a slope ahead (slope_start_m > 0): gravity follows the ground under the centre of mass
    slope_ahead = F[F_SLOPE_FROM] > 0.0 and F[F_SLOPE_RAD] != 0.0
    x0_along = S[S_X0] * ch + S[S_Y0] * sh
    slope_now = np.nan  # the angle gravity was last turned to (NaN: not yet this call)
    vestibular = model >= VESTIBULAR_FROM
    # gravity's tilt from the ground's normal along the heading (rad, + uphill) as the body's
    # sense of vertical reads it: 0 before revision 6 (and on level ground), where every lean
    # below is the ground's as it always was, bit for bit (x − 0.0, 0.0 · y + 1.0 · z)
    grav_tilt = F[F_SLOPE_RAD] if vestibular and not slope_ahead else 0.0
    tilt_s = np.sin(grav_tilt)  # its sine and cosine, for the torso's tilt from gravity's up
    tilt_c = np.cos(grav_tilt)
    taken = 0
    nm = mu.N_PER_LEG
    fs = np.empty(nm)
    ls = np.empty(nm)
    u = np.empty(nm)
    arms = np.empty(3)  # one MTU's moment arms at hip, knee and ankle
    sines = mu.reference_sines(mg)
    pw = np.zeros(1)  # the servos' positive power this step
    n_push = push.shape[0]
    sn = F[F_SENSOR_NOISE]
    sig_sd = np.full(N_SIG, sn)  # each delayed signal's noise SD
    for g in (SIG_DPITCH, SIG_DKNEE_L, SIG_DKNEE_R, SIG_DTHIGH_L, SIG_DTHIGH_R):
        sig_sd[g] = sn * VELOCITY_NOISE_GAIN
    mn = F[F_MOTOR_NOISE]
    sensor_noisy = sn > 0.0
    motor_noisy = mn > 0.0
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

        # --- sense -------------------------------------------------------------------------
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
        com_along = comx * ch + comy * sh
        if slope_ahead:
            a = slope_angle(com_along - x0_along - F[F_SLOPE_FROM], F[F_SLOPE_RAD])
            if a != slope_now:  # level before the slope and on it: nothing to turn
                tilt_gravity(a, ch, sh, F[F_GRAVITY], grav)
                slope_now = a
                if vestibular:
                    grav_tilt = a
                    tilt_s = np.sin(a)
                    tilt_c = np.cos(a)

        f_l = sensor[sadr[0]] + sensor[sadr[1]] + sensor[sadr[2]]
        f_r = sensor[sadr[3]] + sensor[sadr[4]] + sensor[sadr[5]]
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

        pitch = pitch_of(xmat, bid[B_PELVIS], ch, sh) - grav_tilt  # upper-body lean, Θ
        dpitch = 0.0 if step == 0 else (pitch - S[S_PREV_PITCH]) / dt
        S[S_PREV_PITCH] = pitch

        # --- delay: write this step's signals, read those of each pathway's delay ago -------
        buf_sig[SIG_PITCH, w] = pitch
        buf_sig[SIG_DPITCH, w] = dpitch
        buf_sig[SIG_LOAD_L, w] = f_l / bw
        buf_sig[SIG_LOAD_R, w] = f_r / bw
        for s in range(2):
            base = N_CENTRE_JOINTS + s * N_SIDE_JOINTS
            buf_sig[SIG_KNEE_L + 2 * s, w] = qpos[qadr[base + KNEE]]
            buf_sig[SIG_DKNEE_L + 2 * s, w] = qvel[dadr[base + KNEE]]
            # thigh angle from vertical, + forward (flexion): its z axis points hip-ward.
            thigh = grav_tilt - pitch_of(xmat, bid[B_THIGH_L + s], ch, sh)
            prev = S[S_PREV_THIGH_L + s] if step > 0 else thigh
            buf_sig[SIG_THIGH_L + 2 * s, w] = thigh
            buf_sig[SIG_DTHIGH_L + 2 * s, w] = (thigh - prev) / dt
            S[S_PREV_THIGH_L + s] = thigh
        if sensor_noisy:
            for g in range(N_SIG):
                buf_sig[g, w] += sig_sd[g] * rnd.normal(rng)
        r_hip = _delayed(step, C[C_DELAY_HIP], nbuf)
        r_knee = _delayed(step, C[C_DELAY_KNEE], nbuf)
        pitch_d = buf_sig[SIG_PITCH, r_hip]
        dpitch_d = buf_sig[SIG_DPITCH, r_hip]

        # --- gait states ---------------------------------------------------------------------
        heel_strike = False
        for s in range(2):
            contact = contact_l if s == 0 else contact_r
            ankle_x = xpos[bid[B_FOOT_L + s], 0] * ch + xpos[bid[B_FOOT_L + s], 1] * sh
            st = leg[s]
            new, t_off = rx.next_state(
                st,
                t,
                t - S[S_LEGT_L + s],
                S[S_OFF_T_L + s],
                contact,
                leg[2 + (1 - s)] == 1,  # the other leg touched down this step
                com_along,
                ankle_x,
                par[P.d_SI] * F[F_LEG],
                par[P.d_SP],
            )
            S[S_OFF_T_L + s] = t_off
            if new != st:
                leg[s] = new
                S[S_LEGT_L + s] = t
                S[S_OFF_T_L + s] = t
                if new == STANCE:
                    heel_strike = True
                    leg[2 + s] = 1
                    _log_event(ev, S, C, 0.0, s, t, com_along, S[S_FLIGHT_SINCE_HS])
                elif new == SWING:
                    _log_event(ev, S, C, 1.0, s, t, com_along, 0.0)
            else:
                leg[2 + s] = 0
        # Flight phase: neither foot on the ground (for running's criterion).
        if not contact_l and not contact_r:
            S[S_FLIGHT_T] += dt
            if S[S_FLIGHT_T] >= 0.01:
                S[S_FLIGHT_SINCE_HS] = 1.0
        else:
            S[S_FLIGHT_T] = 0.0

        # --- reflexes: each leg's muscle stimulations ----------------------------------------
        pd_trunk = rx.trunk_pd(par, pitch_d, dpitch_d)
        for s in range(2):
            o = 1 - s
            k0 = s * nm
            for i in range(nm):
                r = _delayed(step, mdelay[i], nbuf)
                fs[i] = buf_f[k0 + i, r]
                ls[i] = buf_l[k0 + i, r]
            share = rx.load_share(
                buf_sig[SIG_LOAD_L + s, r_hip],
                buf_sig[SIG_LOAD_L, r_hip],
                buf_sig[SIG_LOAD_R, r_hip],
            )
            # the placement target, for a leg preparing to land
            target = 0.0
            if leg[s] == STANCE_PREP:
                ox = xpos[bid[B_FOOT_L + o], 0] * ch + xpos[bid[B_FOOT_L + o], 1] * sh
                target = servos.thigh_target(model, par, com_along - ox, v_along, F[F_TARGET_V])
            rx.stimulate(
                u,
                leg[s],
                par,
                fs,
                ls,
                pd_trunk,
                share,
                buf_sig[SIG_KNEE_L + 2 * s, r_knee],
                buf_sig[SIG_DKNEE_L + 2 * s, r_knee],
                buf_sig[SIG_LOAD_L + o, r_knee],
                pitch_d,
                buf_sig[SIG_THIGH_L + 2 * s, r_hip],
                buf_sig[SIG_DTHIGH_L + 2 * s, r_hip],
                target,
            )
            if motor_noisy:
                for i in range(nm):
                    u[i] += mn * rnd.normal(rng)
            for i in range(nm):
                exc[k0 + i] = _clip(u[i], mu.U_MIN, mu.U_MAX)

        # --- muscles: activation, fibres, forces, metabolic rates; joint torques and stops ---
        for j in range(qfrc.shape[0]):
            qfrc[j] = 0.0
        alpha = F[F_ALPHA_ACT]
        for s in range(2):
            base = N_CENTRE_JOINTS + s * N_SIDE_JOINTS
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
                lmtu = mu.mtu_length_and_arms(
                    mg[k], lopt, lsl, mp[k, mu.P_RHO], sines[k], qh, qk, qa, arms
                )
                old = lce[k]
                new_l = mu.integrate_fibre(old, lmtu, act[k], f0, lopt, lsl, dt)
                v = (new_l - old) / dt
                lce[k] = new_l
                vce[k] = v
                fse, fc = mu.mtu_forces(new_l, lmtu, act[k], f0, lopt, lsl, v)
                fmtu[k] = fse
                fce[k] = fc
                metab[k] = metabolic_rate(
                    model,
                    exc[k],
                    act[k],
                    new_l / lopt,
                    fc,
                    v,
                    mp[k, mu.P_MASS],
                    mp[k, mu.P_LAMBDA],
                    mp[k, mu.P_RHO],
                )
                buf_f[k, w] = fse / f0
                buf_l[k, w] = new_l / lopt
                if sensor_noisy:
                    buf_f[k, w] += sn * rnd.normal(rng)
                    buf_l[k, w] += sn * rnd.normal(rng)
                th -= mg[k, 0, 0] * arms[0] * fse
                tk -= mg[k, 1, 0] * arms[1] * fse
                ta -= mg[k, 2, 0] * arms[2] * fse
            tau_m[3 * s + 0] = th
            tau_m[3 * s + 1] = tk
            tau_m[3 * s + 2] = ta
            d_h = dadr[base + HIP_FLEX]
            d_k = dadr[base + KNEE]
            d_a = dadr[base + ANKLE]
            qfrc[d_h] += th + joint_stop(model, 0, qh, qvel[d_h])
            qfrc[d_k] += tk + joint_stop(model, 1, qk, qvel[d_k])
            qfrc[d_a] += ta + joint_stop(model, 2, qa, qvel[d_a])

        # --- servos (kp explicit here; kd as the joints' implicit damping) --------------------
        pw[0] = 0.0
        tau2 = servos.spine(par, qpos, qvel, qfrc, damping, qadr, dadr, full_servo, pw, 0.0)
        pel = bid[B_PELVIS]
        p_roll = roll_of(xmat, pel, ch, sh)
        p_yaw = _wrap(_yaw_of(xmat, pel) - heading)
        for s in range(2):
            o = 1 - s
            # the toe box's load stiffens the toes' spring from revision 7 on (F_WINDLASS > 0)
            kp_toe = servos.toe_stiffness(par[P.kp_toe], F[F_WINDLASS], sensor[sadr[3 * s + 2]])
            tau2 = servos.arms_and_toe(
                par,
                s,
                qpos,
                qvel,
                qfrc,
                damping,
                qadr,
                dadr,
                full_servo,
                toe_passive,
                kp_toe,
                pw,
                tau2,
            )
            if planar:
                continue
            ox = xpos[bid[B_FOOT_L + o], 0]
            oy = xpos[bid[B_FOOT_L + o], 1]
            tau2 = servos.hip_frontal_and_heading(
                par,
                s,
                leg[s] == STANCE or leg[s] == SWING_INIT,
                p_roll,
                p_yaw,
                -(comx - ox) * sh + (comy - oy) * ch,
                v_across,
                qpos,
                qvel,
                qfrc,
                damping,
                qadr,
                dadr,
                full_servo,
                pw,
                tau2,
            )
        for j in range(6):
            tau2 += tau_m[j] * tau_m[j]

        # --- effort integrals ----------------------------------------------------------------
        e = F[F_BASAL]
        a2 = 0.0
        for k in range(mu.N_MUSCLES):
            e += metab[k]
            a2 += act[k] * act[k]
        if model >= 2:
            # the servos stand for muscles the model lacks: their positive work at a muscle's
            # efficiency
            e += pw[0] / SERVO_WORK_EFFICIENCY
        A[A_METAB] += e * dt
        A[A_ACT2] += a2 * dt
        A[A_TAU2] += tau2 * dt

        # --- head velocity relative to the COM, for K_headv -----------------------------------
        hb = bid[B_HEAD]
        hx = xpos[hb, 0]
        hy = xpos[hb, 1]
        if step > 0:
            hvx = (hx - S[S_HEADX]) / dt - vx
            hvy = (hy - S[S_HEADY]) / dt - vy
            S[S_HVMAX_X] = max(S[S_HVMAX_X], abs(hvx * ch + hvy * sh))
            S[S_HVMAX_Y] = max(S[S_HVMAX_Y], abs(-hvx * sh + hvy * ch))
        S[S_HEADX] = hx
        S[S_HEADY] = hy

        # --- objective terms: every 10 ms and at each heel strike ------------------------------
        timed = step % n_eval == 0
        if timed or heel_strike:
            A[A_NEVAL] += 1.0
            fell = comz < FALL_HEIGHT
            if fell:
                A[A_FALL] += obj.K_FALL
                if S[S_FELL] == 0.0:
                    S[S_FELL] = 1.0
                    S[S_FALL_T] = t
            hup_x = xmat[hb, 2] * ch + xmat[hb, 5] * sh
            hup_y = -xmat[hb, 2] * sh + xmat[hb, 5] * ch
            hup_z = xmat[hb, 8]
            A[A_HEAD] += obj.head_term(
                np.arctan2(hup_x, hup_z) - grav_tilt, np.arctan2(hup_y, hup_z)
            )
            tb = bid[B_TORSO]
            # the torso's z axis against gravity's up, (sin, cos) of the tilt along the heading
            up = tilt_s * (xmat[tb, 2] * ch + xmat[tb, 5] * sh) + tilt_c * xmat[tb, 8]
            tilt = np.arccos(_clip(up, -1.0, 1.0))
            A[A_TORSO] += obj.torso_term(p_yaw, tilt)
            if contact_l and pts_l == 1:
                A[A_FOOT] += obj.K_FOOT
            if contact_r and pts_r == 1:
                A[A_FOOT] += obj.K_FOOT
            if heel_strike or t - S[S_HS_T] >= MAX_STEP_S:
                dtt = t - S[S_HS_T]
                if dtt > 1e-6:
                    vxa = (comx - S[S_HS_X]) / dtt
                    vya = (comy - S[S_HS_Y]) / dtt
                    A[A_VEL] += obj.velocity_term(
                        vxa * ch + vya * sh, -vxa * sh + vya * ch, F[F_TARGET_V]
                    )
                A[A_HEADV] += obj.head_velocity_term(S[S_HVMAX_X], S[S_HVMAX_Y], F[F_TARGET_V])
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
                A[A_FALL] += obj.K_FALL * remaining
                S[S_DONE] = 1.0
                taken += 1
                break

        # --- pushes: the external forces acting over this step ------------------------------
        if n_push > 0:
            for i in range(n_push):
                b = int(push[i, PUSH_BODY])
                for k in range(6):
                    xfrc[b, k] = 0.0
            for i in range(n_push):
                if push[i, PUSH_STEP0] <= step < push[i, PUSH_STEP1]:
                    b = int(push[i, PUSH_BODY])
                    xfrc[b, 0] += push[i, PUSH_FX]
                    xfrc[b, 1] += push[i, PUSH_FY]
                    xfrc[b, 2] += push[i, PUSH_FZ]

        # --- step ----------------------------------------------------------------------------
        _call_step(step_addr, m_addr, d_addr)
        S[S_STEP] = step + 1
        S[S_T] = (step + 1) * dt
        taken += 1
    return taken
