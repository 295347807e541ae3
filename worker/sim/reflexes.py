"""The reflex controller of the legs (main article §4; Geyer & Herr 2010's reflexes).

Each leg runs a four-state machine, STANCE → SWING_INITIATION → SWING → STANCE_PREPARATION →
STANCE, and each of its eight muscles gets a stimulation u = p (pre-stimulation) + the feedback
terms of its state (the phase table in docs/model.md), clipped to [U_MIN, U_MAX] by the loop.

Everything here is compiled (numba) and called from the loop in `kernel.py` once per leg and
physics step; the feedback signals arrive already delayed. Parameters are read from the vector
`par` by name (`PIdx`).
"""

from __future__ import annotations

from numba import njit

from . import muscles as mu
from .params import PIdx as P

# Leg states.
STANCE, SWING_INIT, SWING, STANCE_PREP = 0, 1, 2, 3
STATE_NAMES = ("stance", "swing_initiation", "swing", "stance_preparation")

#: A stance foot off the ground this long (s) has lifted off: the leg is in swing [ours].
LIFT_OFF_S = 0.02
#: A swing foot touching within this long (s) of lift-off is a scuff, not a touchdown [ours].
MIN_SWING_S = 0.05


@njit(cache=True)
def next_state(st, t, t_in, t_off, contact, other_landed, com_along, ankle_x, d_si_m, d_sp):
    """The leg's next state, and the last time (s) its foot was seen on the ground in stance.

    st: the current state, entered t_in s ago; t_off: the last time the stance foot was seen in
    contact; contact: this foot's contact; other_landed: the other leg touched down this step;
    com_along, ankle_x: the COM's and this ankle's position along the heading (m); d_si_m: the
    swing-initiation distance d_SI in metres; d_sp: the stance-preparation distance d_SP (m).
    """
    new = st
    if st == STANCE:
        # swing initiation at contralateral contact, or when the COM has passed the foot by d_SI
        if other_landed or com_along - ankle_x > d_si_m:
            new = SWING_INIT
        elif not contact:
            if t - t_off > LIFT_OFF_S:
                new = SWING
        else:
            t_off = t
    elif st == SWING_INIT:
        if not contact:
            new = SWING
    elif st == SWING:
        # a touch behind the COM is a scuff of the trailing foot, not a touchdown
        if contact and t_in > MIN_SWING_S and ankle_x > com_along:
            new = STANCE
        elif ankle_x - com_along > d_sp:
            new = STANCE_PREP
    elif st == STANCE_PREP and contact:
        new = STANCE
    return new, t_off


@njit(cache=True)
def trunk_pd(par, pitch_d, dpitch_d):
    """The stance hips' trunk balance, K_p (Θ − θ_ref) + D_p Θ̇ (+ calls for hip extension)."""
    return par[P.K_trunk] * (pitch_d - par[P.theta_ref]) + par[P.D_trunk] * dpitch_d


@njit(cache=True)
def stimulate(
    u,
    st,
    par,
    fs,
    ls,
    pd_trunk,
    share,
    knee_d,
    dknee_d,
    load_other_d,
    pitch_d,
    thigh_d,
    dthigh_d,
    thigh_target,
):
    """Write one leg's eight muscle stimulations into u (before clipping).

    fs, ls: each muscle's delayed normalised force F̃ = F_MTU/F0 and fibre length l̃ = l_CE/l_opt;
    pd_trunk: `trunk_pd`; share: this leg's share of the load on both feet; knee_d, dknee_d:
    the delayed knee angle and rate; load_other_d: the other foot's delayed load (body weights);
    pitch_d: the delayed upper-body pitch Θ; thigh_d, dthigh_d: the delayed thigh angle from
    vertical and its rate; thigh_target: the SIMBICON thigh target (`servos.thigh_target`).
    """
    # Pre-stimulations.
    u[mu.SOL] = par[P.p_SOL]
    u[mu.TA] = par[P.p_TA]
    u[mu.GAS] = par[P.p_GAS]
    u[mu.VAS] = par[P.p_VAS]
    u[mu.HAM] = par[P.p_HAM]
    u[mu.RF] = par[P.p_RF]
    u[mu.GLU] = par[P.p_GLU]
    u[mu.HFL] = par[P.p_HFL]
    # TA's length feedback G_TA (l̃_TA − H_TA), in every state
    ta_len = par[P.G_TA] * max(0.0, ls[mu.TA] - par[P.H_TA])
    if st in (STANCE, SWING_INIT):
        # positive force feedback of the stance extensors; TA inhibited by SOL's force
        u[mu.SOL] += par[P.G_SOL] * fs[mu.SOL]
        u[mu.TA] += ta_len - par[P.G_SOL_TA] * fs[mu.SOL]
        u[mu.GAS] += par[P.G_GAS] * fs[mu.GAS]
        u[mu.VAS] += par[P.G_VAS] * fs[mu.VAS]
        # VAS knee-overextension inhibition, while the knee extends past θ_EH
        if knee_d < par[P.theta_knee_overext] and dknee_d < 0.0:
            u[mu.VAS] -= par[P.k_knee_overext] * (par[P.theta_knee_overext] - knee_d)
        # trunk balance: extension to HAM and GLU, flexion to HFL, weighted by the leg's load
        u[mu.HAM] += share * max(0.0, pd_trunk)
        u[mu.GLU] += share * max(0.0, pd_trunk)
        u[mu.HFL] += share * max(0.0, -pd_trunk)
        if st == SWING_INIT:
            u[mu.RF] += par[P.s_RF]
            u[mu.VAS] -= par[P.s_VAS] * load_other_d
            u[mu.GLU] -= par[P.s_GLU]
            u[mu.HFL] += par[P.s_HFL]
    elif st == SWING:
        u[mu.TA] += ta_len
        # late-swing retraction: HAM and GLU force feedback stop the leg
        u[mu.HAM] += par[P.G_HAM] * fs[mu.HAM]
        u[mu.GLU] += par[P.G_GLU] * fs[mu.GLU]
        # hip flexion: the lean term, HFL's length feedback, inhibited by HAM's stretch
        u[mu.HFL] += (
            par[P.k_lean] * (pitch_d - par[P.theta_ref])
            + par[P.G_HFL] * max(0.0, ls[mu.HFL] - par[P.H_HFL])
            - par[P.G_HAM_HFL] * max(0.0, ls[mu.HAM] - par[P.H_HAM_HFL])
        )
    else:  # STANCE_PREP: muscle PD on hip and knee towards the placement targets (the knee's
        # gains its own from revision 5 on)
        u[mu.TA] += ta_len
        tau_hip = par[P.K_sp] * (thigh_target - thigh_d) - par[P.D_sp] * dthigh_d
        # the knee's own gains from revision 5 on; before it ParamSpace.vector gives them K_sp's
        # and D_sp's values (the hip's)
        tau_knee = par[P.K_sp_knee] * (par[P.knee_target_sp] - knee_d) - par[P.D_sp_knee] * dknee_d
        u[mu.HFL] += max(0.0, tau_hip)
        u[mu.GLU] += max(0.0, -tau_hip)
        u[mu.HAM] += max(0.0, -tau_hip) + max(0.0, tau_knee)
        u[mu.VAS] += max(0.0, -tau_knee)


@njit(cache=True)
def load_share(load_self_d, load_l_d, load_r_d):
    """This leg's share of the (delayed) load on both feet, in [0, 1]."""
    share = load_self_d / (load_l_d + load_r_d + 1e-6)
    if share < 0.0:
        return 0.0
    if share > 1.0:
        return 1.0
    return share
