"""Simulation speed, from one run on the same model and the same states.

Prints: the full rollout's time per step (muscles, controller, objective and mj_step, all in
the compiled loop) divided by bare mj_step's; simulated seconds per wall-clock second on one
core; and the peak resident memory of this process after evaluating rollouts. Then each
physics setting's effect (docs/model.md, "Speed"): the shipped settings, each of their choices
undone, and the alternatives that were measured against them, every row timed in the same run,
the settings taken in turn within each repeat so that a loaded machine slows them alike.

"Bare" replays the very same trajectory: the rollout's applied joint forces and joint damping
are recorded step by step, then a fresh copy of the initial state is stepped with mj_step alone
(in a compiled loop that only copies those forces in), which reproduces the rollout's states
bit for bit while doing none of gaitlab's work. Full and bare advance in turns of SEGMENT
steps; each segment's time is the median over the repeats, and a row's time their sum. A setting that changes the dynamics has a
trajectory of its own, recorded under it, so its bare step replays its own states; "same" says
whether they are the shipped settings' states bit for bit. The compiled loop's own cost is
timed with a step that does nothing (the loop over a frozen state).

With --instructions each row's bare replay also runs under valgrind's callgrind, which counts
the instructions executed inside mj_step (bench/step_replay.py): a cost that the load of a
shared machine does not disturb.

    python -m bench.sim_speed [--planar] [--seconds 5] [--repeats 5] [--quick] [--instructions]
                              [--params FILE [--model N] | --controller NAME]
"""

from __future__ import annotations

import argparse
import copy
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numba import cfunc, njit, types

from worker.optimize.library import load_controller
from worker.sim import SimConfig, load_params, param_space
from worker.sim import body as bd
from worker.sim.kernel import MJ_STEP_ADDRESS, _call_step
from worker.sim.rollout import Rollout


@njit(cache=True)
def _bare(step_addr, m_addr, d_addr, qfrc, damping, forces, dampings):
    for i in range(forces.shape[0]):
        qfrc[:] = forces[i]
        damping[:] = dampings[i]
        _call_step(step_addr, m_addr, d_addr)


@cfunc(types.void(types.uint64, types.uint64))
def _no_step(m_addr, d_addr):  # the compiled loop's own cost: a step that does nothing
    pass


Change = Callable[[mujoco.MjModel], None]


@dataclass(frozen=True)
class Setting:
    """One row of the table: a change of the shipped model (None: as shipped), and whether the
    full rollout can run under it (False: only the bare step on the shipped states, for a
    change the controller cannot do without, such as its touch sensors)."""

    name: str
    change: Change | None = None
    spec_change: Callable[[mujoco.MjSpec], None] | None = None
    full: bool = True


def _opt(**fields) -> Change:
    def change(m: mujoco.MjModel) -> None:
        for key, value in fields.items():
            if key == "disable":
                m.opt.disableflags |= int(value)
            elif key == "restore":  # a disabled stage back on
                m.opt.disableflags &= ~int(value)
            else:
                setattr(m.opt, key, value)

    return change


D = mujoco.mjtDisableBit
SETTINGS = (
    Setting("shipped: foot-ground pairs, no islands"),
    Setting("broad phase instead of pairs", spec_change=bd.broad_phase_collisions),
    Setting("  and its midphase off", _opt(disable=D.mjDSBL_MIDPHASE), bd.broad_phase_collisions),
    Setting("constraint islands on", _opt(restore=D.mjDSBL_ISLAND)),
    Setting(
        "as before: broad phase, islands",
        _opt(restore=D.mjDSBL_ISLAND),
        bd.broad_phase_collisions,
    ),
    Setting("touch sensors off (bare only)", _opt(disable=D.mjDSBL_SENSOR), full=False),
    Setting("parent filter off", _opt(disable=D.mjDSBL_FILTERPARENT)),
    Setting("Newton, 10 iterations", _opt(iterations=10)),
    Setting("Newton, 5 iterations", _opt(iterations=5)),
    Setting("Newton, 2 iterations", _opt(iterations=2)),
    Setting("Newton, 1 iteration", _opt(iterations=1)),
    Setting("ls_iterations 3", _opt(ls_iterations=3)),
    Setting("tolerance 1e-6", _opt(tolerance=1e-6)),
    Setting("no warm start", _opt(disable=D.mjDSBL_WARMSTART)),
    Setting("sparse Jacobian", _opt(jacobian=mujoco.mjtJacobian.mjJAC_SPARSE)),
    Setting("elliptic cones", _opt(cone=mujoco.mjtCone.mjCONE_ELLIPTIC)),
    Setting("PGS solver", _opt(solver=mujoco.mjtSolver.mjSOL_PGS)),
    Setting("CG solver", _opt(solver=mujoco.mjtSolver.mjSOL_CG)),
    Setting("explicit joint damping (no eulerdamp)", _opt(disable=D.mjDSBL_EULERDAMP)),
)
QUICK = {0, 4, 5}  # --quick: the shipped settings, as before, and the sensors


def base_model(cfg: SimConfig, setting: Setting) -> mujoco.MjModel:
    if setting.spec_change is None:
        m = copy.copy(bd.build_model(cfg.stature, cfg.mass, cfg.planar, cfg.model))
    else:
        spec = bd.build_spec(cfg.stature, cfg.mass, cfg.planar, bd.geometry_revision(cfg.model))
        setting.spec_change(spec)
        m = spec.compile()
    if setting.change is not None:
        setting.change(m)
    return m


@dataclass
class Trajectory:
    start: dict[str, np.ndarray]  # qpos, qvel and warm start before the first step
    forces: np.ndarray
    dampings: np.ndarray
    final_qpos: np.ndarray
    contacts: float  # mean contacts a step
    rows: float  # mean constraint rows a step
    stable: bool


def record(values, cfg: SimConfig, model: mujoco.MjModel) -> Trajectory:
    """The rollout's applied forces and damping, step by step (untimed)."""
    ro = Rollout(values, cfg, model)
    start = {
        "qpos": ro.d.qpos.copy(),
        "qvel": ro.d.qvel.copy(),
        "warmstart": ro.d.qacc_warmstart.copy(),
    }
    forces, damps, ncon, nefc = [], [], 0, 0
    while not ro.done:
        ro.advance(1)
        forces.append(ro.d.qfrc_applied.copy())
        damps.append(ro.m.dof_damping.copy())
        ncon += ro.d.ncon
        nefc += ro.d.nefc
    n = len(forces)
    stable = ro.d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    return Trajectory(
        start, np.array(forces), np.array(damps), ro.d.qpos.copy(), ncon / n, nefc / n, stable
    )


def instructions(model: mujoco.MjModel, tr: Trajectory, directory: Path, name: str) -> float:
    """Instructions executed inside mj_step per step of the bare replay, counted by callgrind
    (bench/step_replay.py): the same for a setting on a quiet machine and on a loaded one."""
    mujoco.mj_saveModel(model, str(directory / f"{name}.mjb"), None)
    np.savez(
        directory / f"{name}.npz",
        **tr.start,
        forces=tr.forces,
        dampings=tr.dampings,
        final_qpos=tr.final_qpos,
    )
    out = directory / f"{name}.callgrind"
    run = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--toggle-collect=mj_step",
            f"--callgrind-out-file={out}",
            sys.executable,
            "-m",
            "bench.step_replay",
            str(directory),
            name,
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    collected = re.search(r"Collected : (\d+)", run.stderr)
    assert collected, run.stderr[-2000:]
    return int(collected.group(1)) / len(tr.forces)


#: Full and bare rollouts advance in turns of this many steps, so that both see the same load.
SEGMENT = 250


def time_segments(values, cfg, model, tr: Trajectory, full: bool) -> np.ndarray:
    """Seconds of each SEGMENT steps of the full rollout (row 0; NaN without `full`) and of
    the bare replay of its states (row 1), taken in turns."""
    ro = Rollout(values, cfg, model)
    rb = Rollout(values, cfg, model)
    n = len(tr.forces) // SEGMENT
    out = np.full((2, n), np.nan)
    for k in range(n):
        if full:
            t0 = time.perf_counter()
            ro.advance(SEGMENT)
            out[0, k] = time.perf_counter() - t0
        lo, hi = k * SEGMENT, (k + 1) * SEGMENT
        t0 = time.perf_counter()
        _bare(
            MJ_STEP_ADDRESS,
            rb.m._address,
            rb.d._address,
            rb.d.qfrc_applied,
            rb.m.dof_damping,
            tr.forces[lo:hi],
            tr.dampings[lo:hi],
        )
        out[1, k] = time.perf_counter() - t0
    if n * SEGMENT == len(tr.forces):
        assert np.array_equal(rb.d.qpos, tr.final_qpos), "the bare replay left the states"
    return out


def time_loop_alone(values, cfg, model, steps: int) -> float:
    """The compiled loop with a step that does nothing: its own cost on a frozen state."""
    ro = Rollout(values, cfg, model)
    t0 = time.perf_counter()
    ro.advance(steps, _no_step.address)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--planar", action="store_true")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated time per rollout")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--params", help="a parameter set (JSON) on the supplement's configuration")
    p.add_argument(
        "--controller", help="a shipped controller (name or file), on its own configuration"
    )
    p.add_argument("--model", type=int, default=1, help="model revision (SimConfig.model)")
    p.add_argument("--quick", action="store_true", help="only the shipped and former settings")
    p.add_argument(
        "--instructions",
        action="store_true",
        help="also count each bare step's instructions with valgrind (minutes a row)",
    )
    a = p.parse_args()
    if a.controller:
        c = load_controller(a.controller)
        cfg = c.config().replace(duration=a.seconds, stop_on_fall=False)
        values = dict(c.values)
    else:
        cfg = SimConfig(planar=a.planar, duration=a.seconds, stop_on_fall=False, model=a.model)
        values = load_params(a.params) if a.params else param_space(cfg).initial
    rows = [s for i, s in enumerate(SETTINGS) if not a.quick or i in QUICK]

    shipped = rows[0]
    models = {shipped.name: base_model(cfg, shipped)}
    tracks = {shipped.name: record(values, cfg, models[shipped.name])}
    steps = len(tracks[shipped.name].forces) // SEGMENT * SEGMENT
    time_segments(values, cfg, models[shipped.name], tracks[shipped.name], True)  # compiles
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before the other models
    # a diverging setting's warnings are counted in its data and reported in the table, not
    # printed and logged to MUJOCO_LOG.TXT
    mujoco.set_mju_user_warning(lambda message: None)
    for s in rows[1:]:
        models[s.name] = base_model(cfg, s)
        tracks[s.name] = record(values, cfg, models[s.name if s.full else shipped.name])

    # every setting in turn within each repeat; per segment the median over the repeats
    times = {s.name: [] for s in rows}
    loop: list[float] = []
    for _ in range(a.repeats):
        for s in rows:
            if tracks[s.name].stable:
                times[s.name].append(
                    time_segments(values, cfg, models[s.name], tracks[s.name], s.full)
                )
        loop.append(time_loop_alone(values, cfg, models[shipped.name], steps))

    def per_step(name: str, row: int) -> float:
        return float(np.median(np.array(times[name])[:, row, :], axis=0).sum()) / steps

    full = {s.name: per_step(s.name, 0) for s in rows if times[s.name]}
    bare = {s.name: per_step(s.name, 1) for s in rows if times[s.name]}
    o, b = full[shipped.name], bare[shipped.name]
    counts: dict[str, float] = {}
    if a.instructions:
        with tempfile.TemporaryDirectory() as tmp:
            for i, s in enumerate(rows):
                tr = tracks[s.name]
                if tr.stable:
                    counts[s.name] = instructions(models[s.name], tr, Path(tmp), f"row{i}")
    kind = "planar" if a.planar else "3D"
    print(
        f"model: {kind}, revision {cfg.model}, timestep {cfg.timestep * 1e3:.1f} ms, "
        f"{steps} steps, same states; medians of {a.repeats} repeats"
    )
    print(f"bare mj_step:        {b * 1e6:7.1f} us/step")
    print(f"full rollout step:   {o * 1e6:7.1f} us/step")
    print(f"ratio full / bare:   {o / b:7.3f}   (target <= 1.15)")
    print(f"real-time factor:    {cfg.timestep / o:7.1f} x   (target >= 60 on one core, 3D)")
    alone = np.median(loop) / steps
    print(f"compiled loop alone: {alone * 1e6:7.1f} us/step (with a step that does nothing)")
    print(f"peak RSS:            {rss:7.0f} MB  (target <= 400)")
    print()
    ref = tracks[shipped.name].final_qpos
    print(
        f"| {'setting':40s} | bare us | full us | ratio | real time | vs shipped bare "
        "| same states | contacts | rows |" + (" k instr | vs shipped |" if counts else "")
    )
    print(
        f"|{'-' * 42}|---------|---------|-------|-----------|-----------------|"
        "-------------|----------|------|" + ("---------|------------|" if counts else "")
    )
    for s in rows:
        tr = tracks[s.name]
        if not tr.stable:
            print(f"| {s.name:40s} | diverges (MuJoCo's bad-acceleration warning) | | | | | | | |")
            continue
        sb, sf = bare[s.name], full[s.name]
        same = "yes" if np.array_equal(tr.final_qpos, ref) else "no"
        if not s.full:
            same = "(shipped's)"
        full_cells = (
            f"{sf * 1e6:7.1f} | {sf / sb:5.3f} | {cfg.timestep / sf:8.1f}x"
            if s.full
            else f"{'–':>7s} | {'–':>5s} | {'–':>9s}"
        )
        ir = ""
        if counts:
            ir = f" {counts[s.name] / 1e3:7.1f} | {counts[s.name] / counts[shipped.name]:10.3f} |"
        print(
            f"| {s.name:40s} | {sb * 1e6:7.1f} | {full_cells} | {sb / b:15.3f} | {same:11s} "
            f"| {tr.contacts:8.1f} | {tr.rows:4.1f} |" + ir
        )


if __name__ == "__main__":
    main()
