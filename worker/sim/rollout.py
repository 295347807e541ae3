"""`simulate(params, config) -> Result`: one rollout, from the initial state to the result.

Pure: the same parameters and configuration give bit-identical results. Each call works on its
own copy of the per-process compiled model (the controller writes the joints' damping as the
stance and swing gains swap) and on fresh data.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from . import body as bd
from . import humanlike, noise, servos, world
from . import kernel as K
from . import muscles as mu
from .body import SIDES, anthropometry, build_model
from .config import MUSCLE_GROUPS, SimConfig
from .gaitcycle import gait_cycle_averages
from .layout import LEG_BODIES
from .metabolics import basal_rate
from .objective import EVAL_INTERVAL_S, FLIGHT_FREE_STEPS, evaluate
from .params import ParamError, param_space
from .result import Result
from .stops import guard_ranges_deg, joint_stop

RECORD_INTERVAL_S = 0.01  # trajectories at 100 Hz
MAX_EVENTS = 4096


@dataclass
class _Tables:
    qadr: np.ndarray
    dadr: np.ndarray
    bid: np.ndarray
    sadr: np.ndarray
    contact_geoms: dict[int, int]  # geom id -> side index
    hinge_names: list[str]
    body_names: list[str]


@cache
def _tables(stature: float, mass: float, planar: bool, terrain: bool = False) -> _Tables:
    m = (bd.build_terrain_model if terrain else build_model)(stature, mass, planar)
    names = K.joint_names()
    qadr = np.full(K.N_JOINTS, -1, dtype=np.int64)
    dadr = np.full(K.N_JOINTS, -1, dtype=np.int64)
    for i, n in enumerate(names):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
        if jid >= 0:
            qadr[i] = m.jnt_qposadr[jid]
            dadr[i] = m.jnt_dofadr[jid]
    bid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in K.BODY_KEYS])
    sadr = np.array(
        [
            m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"touch_{p}_{s}")]
            for s in SIDES
            for p in ("heel", "ball", "toe")
        ]
    )
    contact = {}
    for si, s in enumerate(SIDES):
        for p in ("heel", "ball", "toe"):
            contact[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{p}_{s}")] = si
    hinges = [
        m.joint(j).name
        for j in range(m.njnt)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and not m.joint(j).name.startswith("root")
    ]
    bodies = [m.body(b).name for b in range(1, m.nbody)]
    return _Tables(qadr, dadr, bid, sadr, contact, hinges, bodies)


def _model(config: SimConfig, base: mujoco.MjModel | None = None) -> mujoco.MjModel:
    if config.terrain_roughness > 0.0:
        m = copy.copy(
            base
            if base is not None
            else bd.build_terrain_model(config.stature, config.mass, config.planar, config.model)
        )
        h = terrain_heights(config.terrain_roughness, config.terrain_seed)
        m.hfield_data[:] = (h / bd.TERRAIN_RANGE + 0.5).ravel()
        gid = m.geom("terrain").id
        ch, sh = math.cos(config.heading), math.sin(config.heading)
        cx = m.geom_pos[gid, 0]
        m.geom_pos[gid, :2] = (cx * ch, cx * sh)
        m.geom_quat[gid] = (math.cos(config.heading / 2), 0.0, 0.0, math.sin(config.heading / 2))
    else:
        m = copy.copy(
            base
            if base is not None
            else build_model(config.stature, config.mass, config.planar, config.model)
        )
    m.opt.timestep = config.timestep
    if config.model >= 2:
        # the hard ranges of the muscle-driven joints only as a last guard (stops.py)
        for side in SIDES:
            for joint, (lo, hi) in guard_ranges_deg(config.model).items():
                m.joint(f"{joint}_{side}").range[:] = (math.radians(lo), math.radians(hi))
    if config.slope_deg != 0.0 and config.slope_start_m == 0.0:
        # the slope from the start; one ahead turns gravity in the compiled loop (slope_angle)
        m.opt.gravity[:] = slope_gravity(config.slope_deg, config.heading, m.opt.gravity)
    if config.extra_mass_torso > 0.0 or config.extra_mass_legs > 0.0:
        added = {"torso": config.extra_mass_torso}
        for side in SIDES:
            bodies = [f"{b}_{side}" for b in LEG_BODIES]
            leg = sum(m.body(b).mass[0] for b in bodies)
            for b in bodies:
                added[b] = config.extra_mass_legs * m.body(b).mass[0] / leg
        for name, extra in added.items():
            if extra > 0.0:
                # the segment grows denser: its inertia scales with its mass
                b = m.body(name)
                scale = (b.mass[0] + extra) / b.mass[0]
                b.mass[0] *= scale
                b.inertia[:] *= scale
        mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


#: The uneven ground's correlation length: white noise smoothed by a Gaussian of this SD [m].
TERRAIN_CORRELATION_M = 0.2
#: The ground is level up to this far ahead of the start [m], and fully rough from TERRAIN_FULL_M.
TERRAIN_FLAT_M = 1.0
TERRAIN_FULL_M = 2.0


@cache
def terrain_heights(roughness: float, seed: int) -> np.ndarray:
    """The height field's heights [m] (rows along y, columns along the heading from
    -TERRAIN_BEHIND): Gaussian white noise smoothed over TERRAIN_CORRELATION_M, scaled to an
    SD of `roughness`, level at the start and ramping in over the first metres, within the
    field's range. Deterministic in (roughness, seed)."""
    nrow, ncol = bd.terrain_grid()
    rng = np.random.default_rng([seed, 1])
    h = rng.standard_normal((nrow, ncol))
    sigma = TERRAIN_CORRELATION_M / bd.TERRAIN_CELL
    r = int(math.ceil(3 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    h = np.apply_along_axis(lambda row: np.convolve(row, kernel, mode="same"), 1, h)
    h = np.apply_along_axis(lambda col: np.convolve(col, kernel, mode="same"), 0, h)
    h *= roughness / h.std()
    x = -bd.TERRAIN_BEHIND + bd.TERRAIN_CELL * np.arange(ncol)
    ramp = np.clip((x - TERRAIN_FLAT_M) / (TERRAIN_FULL_M - TERRAIN_FLAT_M), 0.0, 1.0)
    h = np.clip(h * ramp[None, :], -bd.TERRAIN_RANGE / 2, bd.TERRAIN_RANGE / 2)
    h.setflags(write=False)
    return h


def slope_gravity(slope_deg: float, heading: float, gravity) -> np.ndarray:
    """Gravity on a slope of `slope_deg` (uphill + along the heading), the floor kept level:
    the gravity vector rotated about the heading's lateral axis, so that it pulls back (down
    the slope) when walking uphill."""
    out = np.empty(3)
    K.tilt_gravity(
        math.radians(slope_deg),
        math.cos(heading),
        math.sin(heading),
        float(np.linalg.norm(gravity)),
        out,
    )
    return out


def strength_factors(config: SimConfig) -> np.ndarray:
    """Each MTU's factor on F0 (muscles.muscle_names() order): the product of the factors
    that name it, its group's or "all"."""
    names = mu.muscle_names()
    out = np.ones(len(names))
    for key, factor in config.strength:
        target, only = key, None
        if key[-2:] in ("_l", "_r") and key not in MUSCLE_GROUPS:
            target, only = key[:-2], key[-1]
        members = MUSCLE_GROUPS.get(target, (target,))
        for k, name in enumerate(names):
            base, side = name.rsplit("_", 1)
            if base in members and only in (None, side):
                out[k] *= factor
    return out


def push_table(config: SimConfig, body_ids: Mapping[str, int]) -> np.ndarray:
    """The compiled loop's push table: each push's first and end step, body id and world force."""
    dt = config.timestep
    rows = np.zeros((len(config.pushes), K.N_PUSH_COLS))
    ch, sh = math.cos(config.heading), math.sin(config.heading)
    for i, p in enumerate(config.pushes):
        f0, f1, f2 = p.force
        if p.frame == "heading":
            fx, fy, fz = f0 * ch - f1 * sh, f0 * sh + f1 * ch, f2
        else:
            fx, fy, fz = f0, f1, f2
        step0 = round(p.time / dt)
        rows[i, K.PUSH_STEP0] = step0
        rows[i, K.PUSH_STEP1] = step0 + max(1, round(p.duration / dt))
        rows[i, K.PUSH_BODY] = body_ids[p.body]
        rows[i, K.PUSH_FX], rows[i, K.PUSH_FY], rows[i, K.PUSH_FZ] = fx, fy, fz
    return rows


def _quat_yaw_pitch(yaw: float, pitch: float) -> np.ndarray:
    qy = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qp = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qy, qp)
    return out


def _lowest_contact_point(m: mujoco.MjModel, d: mujoco.MjData, geoms) -> tuple[float, list[float]]:
    per_side = [np.inf, np.inf]
    for gid, side in geoms.items():
        if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            # capsule axis is the geom's z: its ends reach ±half-length along it
            axis_z = d.geom_xmat[gid, 8]
            low = d.geom_xpos[gid, 2] - m.geom_size[gid, 0] - abs(axis_z) * m.geom_size[gid, 1]
        else:
            half = m.geom_size[gid]
            R = d.geom_xmat[gid].reshape(3, 3)
            low = d.geom_xpos[gid, 2] - float(np.abs(R[2]) @ half)
        per_side[side] = min(per_side[side], low)
    return min(per_side), per_side


class Rollout:
    """One rollout's state: the model and data, the compiled loop's arrays, the recorder."""

    def __init__(
        self,
        values: Mapping[str, float],
        config: SimConfig,
        base_model: mujoco.MjModel | None = None,
    ):
        """`base_model`: a compiled model of the configuration's body and revision to use
        instead of the per-process one, e.g. with other solver settings (bench.sim_speed); the
        configuration's changes are made on a copy of it as on the usual one."""
        if not isinstance(config, SimConfig):
            raise TypeError("config: expected a SimConfig")
        self.config = config
        self.space = param_space(config)
        self.values = self.space.validate(values)
        self.par = self.space.vector(self.values)
        self.m = _model(config, base_model)
        self.d = mujoco.MjData(self.m)
        self.tab = _tables(config.stature, config.mass, config.planar, config.terrain_roughness > 0)
        self.anthro = anthropometry(config.stature, config.mass)
        self.mp, self.mg = mu.muscle_tables(config.mass / 72.0, self.anthro.leg_length / 0.93)
        if config.strength:
            # a stronger or weaker muscle has more or less cross-section: F0 and its mass scale
            factor = strength_factors(config)
            self.mp[:, mu.P_F0] *= factor
            self.mp[:, mu.P_MASS] *= factor
        self.push = push_table(config, {self.m.body(b).name: b for b in range(1, self.m.nbody)})
        self.rng = noise.seed_state(config.noise_seed)
        self._init_state()

    # -----------------------------------------------------------------------------------------
    def _init_state(self) -> None:
        c, m, d, tab, v = self.config, self.m, self.d, self.tab, self.values
        d.qpos[:] = m.qpos0
        pitch = math.radians(v["init_pitch_deg"])
        if c.planar:
            d.qpos[2] = pitch
        else:
            d.qpos[3:7] = _quat_yaw_pitch(c.heading, pitch)
        names = K.joint_names()
        for s in SIDES:
            for j in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
                d.qpos[tab.qadr[names.index(f"{j}_{s}")]] = math.radians(v[f"init_{j}_{s}_deg"])
            d.qpos[tab.qadr[names.index(f"elbow_flexion_{s}")]] = v["elbow_target"]
        mujoco.mj_kinematics(m, d)
        low, per_side = _lowest_contact_point(m, d, tab.contact_geoms)
        d.qpos[1 if c.planar else 2] -= low
        per_side = [p - low for p in per_side]
        speed = v["init_speed"]
        if c.planar:
            d.qvel[0] = speed
        else:
            d.qvel[0] = speed * math.cos(c.heading)
            d.qvel[1] = speed * math.sin(c.heading)
        mujoco.mj_forward(m, d)

        dt = c.timestep
        self.nbuf = int(round(0.02 / dt)) + 2
        n = mu.N_MUSCLES
        pre = np.array([v[f"p_{name}"] for name in mu.MUSCLES] * 2)
        self.exc = pre.copy()
        self.act = pre.copy()
        self.lce = np.zeros(n)
        self.fmtu = np.zeros(n)
        self.fce = np.zeros(n)
        self.vce = np.zeros(n)
        self.metab = np.zeros(n)
        self.tau_m = np.zeros(6)
        # fibres start in equilibrium in the initial pose; the delay buffers hold that state
        self.buf_f = np.zeros((n, self.nbuf))
        self.buf_l = np.zeros((n, self.nbuf))
        for s in range(2):
            base = 6 + s * K.N_SIDE_JOINTS
            qh = d.qpos[tab.qadr[base + K.HIP_FLEX]]
            qk = d.qpos[tab.qadr[base + K.KNEE]]
            qa = d.qpos[tab.qadr[base + K.ANKLE]]
            for i in range(mu.N_PER_LEG):
                k = s * mu.N_PER_LEG + i
                f0, lopt, lsl, _, _, rho = self.mp[k]
                lmtu = mu.mtu_length(self.mg[k], lopt, lsl, rho, qh, qk, qa)
                self.lce[k] = mu.equilibrium_fibre_length(lmtu, self.act[k], f0, lopt, lsl)
                self.buf_f[k, :] = mu.f_se(lmtu - self.lce[k], lsl, f0) / f0
                self.buf_l[k, :] = self.lce[k] / lopt
        self.buf_sig = np.zeros((12, self.nbuf))
        # legs: the lower foot stands; with both down, the front one stands and the rear one is
        # in swing initiation; the other is in swing.
        self.leg = np.zeros(4, dtype=np.int64)
        ax = [d.xpos[tab.bid[K.B_FOOT_L + s], 0] for s in range(2)]
        if abs(per_side[0] - per_side[1]) < 0.005:
            front = 0 if ax[0] >= ax[1] else 1
            self.leg[front], self.leg[1 - front] = K.STANCE, K.SWING_INIT
        else:
            lower = 0 if per_side[0] < per_side[1] else 1
            self.leg[lower], self.leg[1 - lower] = K.STANCE, K.SWING
        self.S = np.zeros(K.N_S)
        com = d.subtree_com[1]
        S = self.S
        S[K.S_COMX], S[K.S_COMY], S[K.S_COMZ] = com
        S[K.S_VCOMX], S[K.S_VCOMY] = d.qvel[0], (0.0 if c.planar else d.qvel[1])
        S[K.S_HS_X], S[K.S_HS_Y] = com[0], com[1]
        S[K.S_X0], S[K.S_Y0] = com[0], com[1]
        hb = tab.bid[K.B_HEAD]
        S[K.S_HEADX], S[K.S_HEADY] = d.xpos[hb, 0], d.xpos[hb, 1]
        self.A = np.zeros(K.N_A)
        self.ev = np.zeros((MAX_EVENTS, 5))
        self.C = np.zeros(K.N_C, dtype=np.int64)
        self.C[K.C_PLANAR] = int(c.planar)
        self.C[K.C_NSTEPS_EVAL] = max(1, int(round(EVAL_INTERVAL_S / dt)))
        self.C[K.C_NBUF] = self.nbuf
        self.C[K.C_DELAY_HIP] = int(round(0.005 / dt))
        self.C[K.C_DELAY_KNEE] = int(round(0.010 / dt))
        self.C[K.C_DELAY_ANKLE] = int(round(0.020 / dt))
        self.C[K.C_NEV_MAX] = MAX_EVENTS
        self.C[K.C_STOP_ON_FALL] = int(c.stop_on_fall)
        self.C[K.C_MODEL] = c.model
        self.F = np.zeros(K.N_F)
        self.F[K.F_DT] = dt
        self.F[K.F_BW] = c.mass * 9.81
        self.F[K.F_MASS] = c.mass
        self.F[K.F_LEG] = self.anthro.leg_length
        self.F[K.F_TARGET_V] = c.target_speed
        self.F[K.F_HEADING] = c.heading
        self.F[K.F_DURATION] = c.duration
        self.F[K.F_BASAL] = basal_rate(c.mass)
        self.F[K.F_ALPHA_ACT] = 1.0 - math.exp(-dt / mu.TAU_ACT)
        self.F[K.F_SENSOR_NOISE] = c.sensor_noise
        self.F[K.F_MOTOR_NOISE] = c.motor_noise
        self.F[K.F_SLOPE_RAD] = math.radians(c.slope_deg)
        self.F[K.F_SLOPE_FROM] = c.slope_start_m
        self.F[K.F_GRAVITY] = float(np.linalg.norm(self.m.opt.gravity))
        self.F[K.F_WINDLASS] = windlass_gain(self.m) if c.model >= servos.WINDLASS_FROM else 0.0
        self.total_steps = int(round(c.duration / dt))
        self.half_com: float | None = None

    # -----------------------------------------------------------------------------------------
    def advance(self, n_steps: int, step_address: int = K.MJ_STEP_ADDRESS) -> int:
        """Run the compiled loop for up to `n_steps` steps; `step_address` is the C step it
        calls (MuJoCo's mj_step; bench.sim_speed passes one that does nothing, to time the
        loop alone)."""
        d, m, t = self.d, self.m, self.tab
        return K.run_steps(
            step_address,
            m._address,
            d._address,
            n_steps,
            d.qpos,
            d.qvel,
            d.qfrc_applied,
            d.xfrc_applied,
            d.xpos,
            d.xmat,
            d.subtree_com,
            d.sensordata,
            m.dof_damping,
            t.qadr,
            t.dadr,
            t.bid,
            t.sadr,
            self.C,
            self.F,
            self.par,
            self.mp,
            self.mg,
            self.lce,
            self.act,
            self.exc,
            self.fmtu,
            self.fce,
            self.vce,
            self.metab,
            self.tau_m,
            self.buf_f,
            self.buf_l,
            self.buf_sig,
            self.leg,
            self.S,
            self.A,
            self.ev,
            self.push,
            self.rng,
            m.opt.gravity,
        )

    @property
    def done(self) -> bool:
        return self.S[K.S_DONE] != 0.0 or self.S[K.S_STEP] >= self.total_steps

    def _along(self) -> float:
        c = self.config
        return self.S[K.S_COMX] * math.cos(c.heading) + self.S[K.S_COMY] * math.sin(c.heading)

    @property
    def start_along(self) -> float:
        """The centre of mass's start along the heading [m] (where distances are measured from)."""
        c = self.config
        return self.S[K.S_X0] * math.cos(c.heading) + self.S[K.S_Y0] * math.sin(c.heading)

    def run(self) -> Result:
        half = self.total_steps // 2
        recorder = _Recorder(self) if self.config.record else None
        if recorder is None:
            self.advance(half)
            self.half_com = self._along() if not self.done else None
            self.half_t = self.S[K.S_T]
            self.advance(self.total_steps)
        else:
            chunk = max(1, int(round(RECORD_INTERVAL_S / self.config.timestep)))
            recorder.sample()
            while not self.done:
                self.advance(chunk)
                recorder.sample()
                if self.half_com is None and self.S[K.S_STEP] >= half and not self.done:
                    self.half_com = self._along()
                    self.half_t = self.S[K.S_T]
        return self._result(recorder)

    # -----------------------------------------------------------------------------------------
    def _result(self, recorder) -> Result:
        c, S, A = self.config, self.S, self.A
        x0 = self.start_along
        distance = self._along() - x0
        t_end = S[K.S_T]
        fell = S[K.S_FELL] != 0.0
        nev = int(S[K.S_NEV])
        ev = self.ev[:nev]
        hs_all = ev[ev[:, 0] == 0]
        # per heel strike after the start's: a flight phase (≥ 10 ms) since the previous one
        flights = hs_all[FLIGHT_FREE_STEPS:, 4]
        cost, breakdown = evaluate(
            c.objective,
            c.effort,
            c.w_effort,
            A,
            mass=c.mass,
            distance=distance,
            duration=c.duration,
            target_speed=c.target_speed,
            lived=S[K.S_FALL_T] if fell else t_end,
            gait=c.gait,
            grounded_steps=int(np.count_nonzero(flights == 0.0)),
        )
        hs = {
            s: [float(e[2]) for e in ev if e[0] == 0 and int(e[1]) == i]
            for i, s in enumerate(("left", "right"))
        }
        to = {
            s: [float(e[2]) for e in ev if e[0] == 1 and int(e[1]) == i]
            for i, s in enumerate(("left", "right"))
        }
        stride_len, stride_freq = _stride_stats(ev)
        flight = float(np.mean(flights)) if len(flights) else 0.0
        speed_last_half = None
        if self.half_com is not None and not fell and t_end > self.half_t:
            speed_last_half = (self._along() - self.half_com) / (t_end - self.half_t)
        metrics = {
            "duration_s": float(t_end),
            "distance_m": float(distance),
            "mean_speed": float(distance / t_end) if t_end > 0 else 0.0,
            "speed_last_half": None if speed_last_half is None else float(speed_last_half),
            "fell": bool(fell),
            "fall_time": float(S[K.S_FALL_T]) if fell else None,
            "steps": int(len(hs_all)),
            "stride_length_m": stride_len,
            "stride_frequency_hz": stride_freq,
            "cost_of_transport": float(A[K.A_METAB] / (c.mass * distance))
            if distance > 0.5
            else None,
            "metabolic_energy_j": float(A[K.A_METAB]),
            "peak_grf_bw": float(S[K.S_PEAK_GRF]),
            "flight_fraction": flight,
        }
        result = Result(
            cost=cost,
            breakdown=breakdown,
            metrics=metrics,
            events={"heel_strikes": hs, "toe_offs": to},
        )
        if recorder is not None:
            result.trajectories = recorder.finish()
            result.gait_cycle = gait_cycle_averages(result.trajectories, hs, c.mass)
            result.human = humanlike.figures(
                result.trajectories,
                result.gait_cycle,
                result.events,
                result.metrics,
                gait=c.gait,
                target_speed=c.target_speed,
                mass=c.mass,
            )
            result.world = world.world(
                self, float(t_end), np.asarray(result.trajectories["bodies"]["pos"])
            )
        return result


def _stride_stats(ev: np.ndarray) -> tuple[float | None, float | None]:
    """Mean stride length (m) and frequency (Hz) from heel strikes of the same foot, skipping
    each foot's first stride (the start's transient) when there are enough."""
    lengths, times = [], []
    for side in (0, 1):
        h = ev[(ev[:, 0] == 0) & (ev[:, 1] == side)]
        if len(h) < 2:
            continue
        dx = np.diff(h[:, 3])
        dt = np.diff(h[:, 2])
        if len(dx) >= 3:
            dx, dt = dx[1:], dt[1:]
        lengths.extend(dx)
        times.extend(dt)
    if not times:
        return None, None
    return float(np.mean(lengths)), float(1.0 / np.mean(times))


def windlass_gain(m: mujoco.MjModel) -> float:
    """The windlass' stiffness per newton on the toe box, k_w (N·m/rad per N;
    servos.WINDLASS_FROM): the box's centre's lever ahead of the toes' hinge (5.8 cm; the feet
    are the same for every stature) over servos.WINDLASS_ANGLE."""
    lever = float(m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_l"), 0])
    return lever / servos.WINDLASS_ANGLE


class _Recorder:
    """Samples trajectories at 100 Hz between compiled chunks (only when config.record)."""

    def __init__(self, ro: Rollout):
        self.ro = ro
        self.ch, self.sh = math.cos(ro.config.heading), math.sin(ro.config.heading)
        self.names = ro.tab.hinge_names
        self.qadr = [ro.m.joint(n).qposadr[0] for n in self.names]
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "time",
                "q",
                "grf",
                "contact",
                "exc",
                "act",
                "lce",
                "force",
                "power",
                "pos",
                "quat",
                "pelvis",
                "com",
                "moments",
                "soft_stops",
                "hard_stops",
                "toe_stops",
                "toe_springs",
            )
        }
        # the muscle-driven joints: (name, joint table index, stops.py's index), per side
        self.sagittal = [
            (f"{joint}_{s}", K.N_CENTRE_JOINTS + si * K.N_SIDE_JOINTS + jt, j)
            for si, s in enumerate(SIDES)
            for j, (joint, jt) in enumerate(
                (
                    ("hip_flexion", K.HIP_FLEX),
                    ("knee_flexion", K.KNEE),
                    ("ankle_dorsiflexion", K.ANKLE),
                )
            )
        ]
        m = ro.m
        self.joint_ids = [m.joint(n).id for n, _, _ in self.sagittal]
        # the toes' hard range (Table 2's 0–30°) is their only stop: its load is recorded too
        self.toe_ids = [(f"toe_extension_{s}", m.joint(f"toe_extension_{s}").id) for s in SIDES]

    def sample(self) -> None:
        ro, d, m = self.ro, self.ro.d, self.ro.m
        r = self.rows
        r["time"].append(float(ro.S[K.S_T]))
        r["q"].append(np.degrees(d.qpos[self.qadr]))
        grf = np.zeros(4)  # left vertical, left horizontal, right vertical, right horizontal
        f6 = np.zeros(6)
        c = ro.config
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = con.geom1, con.geom2
            side = ro.tab.contact_geoms.get(g2, ro.tab.contact_geoms.get(g1))
            if side is None:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = con.frame.reshape(3, 3)
            fw = f6[:3] @ frame  # world force of geom1 on geom2
            if g1 in ro.tab.contact_geoms:
                fw = -fw
            grf[2 * side] += fw[2]
            grf[2 * side + 1] += fw[0] * math.cos(c.heading) + fw[1] * math.sin(c.heading)
        r["grf"].append(grf / (c.mass * 9.81))
        sa = ro.tab.sadr
        r["contact"].append(
            [int(d.sensordata[sa[3 * s : 3 * s + 3]].sum() > K.CONTACT_N) for s in range(2)]
        )
        r["exc"].append(ro.exc.copy())
        r["act"].append(ro.act.copy())
        lopt = ro.mp[:, mu.P_LOPT]
        r["lce"].append(ro.lce / lopt)
        r["force"].append(ro.fmtu.copy())
        r["power"].append(ro.metab.copy())
        r["pos"].append(d.xpos[1:].copy())
        r["quat"].append(d.xquat[1:].copy())
        pel = ro.tab.bid[K.B_PELVIS]
        R = d.xmat[pel]
        # the kernel's own measures, along the heading
        pitch = float(K.pitch_of(d.xmat, pel, self.ch, self.sh))
        roll = float(K.roll_of(d.xmat, pel, self.ch, self.sh))
        yaw = math.atan2(R[3], R[0]) - c.heading
        r["pelvis"].append((pitch, roll, yaw))
        r["com"].append(d.subtree_com[1].copy())
        # net joint moments of the muscle-driven joints: muscles + soft stop + hard range +
        # passive damping (what inverse dynamics of the recorded motion would give)
        moments, soft, hard = [], [], []
        limit = {}
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT:
                limit[int(d.efc_id[i])] = limit.get(int(d.efc_id[i]), 0.0) + d.efc_force[i]

        def range_torque(jid: int) -> float:
            """The hard range's torque on joint `jid`: a limit pushes into the range."""
            q, f = d.qpos[m.jnt_qposadr[jid]], limit.get(jid, 0.0)
            lo, hi = m.jnt_range[jid]
            return float(f if q < 0.5 * (lo + hi) else -f)

        for k, (_, jt, j) in enumerate(self.sagittal):
            qa, da = ro.tab.qadr[jt], ro.tab.dadr[jt]
            q, dq = d.qpos[qa], d.qvel[da]
            tau_soft = float(joint_stop(c.model, j, q, dq))
            tau_hard = range_torque(self.joint_ids[k])
            soft.append(tau_soft)
            hard.append(tau_hard)
            side, which = divmod(k, 3)
            moments.append(
                ro.tau_m[3 * side + which] + tau_soft + tau_hard - m.dof_damping[da] * dq
            )
        r["moments"].append(moments)
        r["soft_stops"].append(soft)
        r["hard_stops"].append(hard)
        r["toe_stops"].append([range_torque(jid) for _, jid in self.toe_ids])
        # the toes' spring as the kernel applies it (its stiffness under the toe box's load from
        # the windlass' revision on), without its damping
        kp = ro.par[K.P.kp_toe]
        springs = []
        for si, (_, jid) in enumerate(self.toe_ids):
            k = servos.toe_stiffness(kp, ro.F[K.F_WINDLASS], d.sensordata[sa[3 * si + 2]])
            springs.append(-k * d.qpos[m.jnt_qposadr[jid]])
        r["toe_springs"].append(springs)

    def finish(self) -> dict:
        r = self.rows
        q = np.array(r["q"])
        names = mu.muscle_names()
        pel = np.degrees(np.array(r["pelvis"]))
        grf = np.array(r["grf"])

        def cols(arr):
            a = np.array(arr)
            return {n: a[:, i].round(6).tolist() for i, n in enumerate(names)}

        def sagittal(arr):
            a = np.array(arr)
            return {n: a[:, i].round(4).tolist() for i, (n, _, _) in enumerate(self.sagittal)}

        com = np.array(r["com"])
        joints = {n: q[:, i].round(4).tolist() for i, n in enumerate(self.names)}
        joints["pelvis_tilt"] = (-pel[:, 0]).round(4).tolist()  # + posterior tilt
        joints["pelvis_list"] = pel[:, 1].round(4).tolist()  # + left side up
        joints["pelvis_rotation"] = pel[:, 2].round(4).tolist()  # + counter-clockwise (yaw)
        return {
            "time": np.round(r["time"], 6).tolist(),
            "joint_angles_deg": joints,
            "grf_bw": {
                "left_vertical": grf[:, 0].round(4).tolist(),
                "left_horizontal": grf[:, 1].round(4).tolist(),
                "right_vertical": grf[:, 2].round(4).tolist(),
                "right_horizontal": grf[:, 3].round(4).tolist(),
            },
            "contact": {
                "left": [c[0] for c in r["contact"]],
                "right": [c[1] for c in r["contact"]],
            },
            "muscles": {
                "names": names,
                "excitation": cols(r["exc"]),
                "activation": cols(r["act"]),
                "fiber_length": cols(r["lce"]),
                "force": cols(r["force"]),
                "metabolic_power": cols(r["power"]),
            },
            "com": {
                "x": com[:, 0].round(5).tolist(),
                "y": com[:, 1].round(5).tolist(),
                "z": com[:, 2].round(5).tolist(),
            },
            "joint_moments_nm": sagittal(r["moments"]),
            "stop_torques_nm": {
                "soft": sagittal(r["soft_stops"]),
                "hard": {
                    **sagittal(r["hard_stops"]),
                    **{
                        name: np.array(r["toe_stops"])[:, i].round(4).tolist()
                        for i, (name, _) in enumerate(self.toe_ids)
                    },
                },
            },
            "toe_spring_nm": {
                name: np.array(r["toe_springs"])[:, i].round(4).tolist()
                for i, (name, _) in enumerate(self.toe_ids)
            },
            "bodies": {
                "names": self.ro.tab.body_names,
                "pos": np.round(np.array(r["pos"]), 5).tolist(),
                "quat": np.round(np.array(r["quat"]), 5).tolist(),
            },
        }


def simulate(params: Mapping[str, float], config: SimConfig) -> Result:
    """Run one rollout and return its cost, breakdown, metrics, events (and trajectories).

    Raises ParamError (naming the parameter) for a malformed parameter set.
    """
    if isinstance(params, np.ndarray):
        raise ParamError("parameters: expected a mapping of name to value, got an array")
    if not isinstance(params, Mapping):
        raise ParamError(
            f"parameters: expected a mapping of name to value, got {type(params).__name__}"
        )
    return Rollout(params, config).run()


__all__ = ["Rollout", "simulate"]
