"""Simulation speed, from one run on the same model and the same states.

Prints: the full rollout's time per step (muscles, controller, objective and mj_step, all in
the compiled loop) divided by bare mj_step's; simulated seconds per wall-clock second on one
core; and the peak resident memory of this process after evaluating rollouts.

"Bare" replays the very same trajectory: the rollout's applied joint forces and joint damping
are recorded step by step, then a fresh copy of the initial state is stepped with mj_step alone
(in a compiled loop that only copies those forces in), which reproduces the rollout's states
bit for bit while doing none of gaitlab's work.

    python -m bench.sim_speed [--planar] [--seconds 5] [--params data/controllers/x.json]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
from numba import njit

from worker.sim import SimConfig, load_params, param_space
from worker.sim.kernel import MJ_STEP_ADDRESS, _call_step
from worker.sim.rollout import Rollout


@njit(cache=True)
def _bare(step_addr, m_addr, d_addr, qfrc, damping, forces, dampings):
    for i in range(forces.shape[0]):
        qfrc[:] = forces[i]
        damping[:] = dampings[i]
        _call_step(step_addr, m_addr, d_addr)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--planar", action="store_true")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated time per rollout")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--params", help="a parameter set (JSON), e.g. a walking controller")
    a = p.parse_args()
    cfg = SimConfig(planar=a.planar, duration=a.seconds, stop_on_fall=False)
    values = load_params(a.params) if a.params else param_space(cfg).initial

    # the trajectory, step by step (untimed)
    ro = Rollout(values, cfg)
    forces, damps = [], []
    while not ro.done:
        ro.advance(1)
        forces.append(ro.d.qfrc_applied.copy())
        damps.append(ro.m.dof_damping.copy())
    forces, damps = np.array(forces), np.array(damps)
    final_qpos = ro.d.qpos.copy()
    steps = len(forces)

    ours, bare = [], []
    for _ in range(a.repeats + 1):  # the first round compiles and warms up
        r1 = Rollout(values, cfg)
        t0 = time.perf_counter()
        r1.advance(steps)
        ours.append(time.perf_counter() - t0)
        r2 = Rollout(values, cfg)
        t0 = time.perf_counter()
        _bare(
            MJ_STEP_ADDRESS,
            r2.m._address,
            r2.d._address,
            r2.d.qfrc_applied,
            r2.m.dof_damping,
            forces,
            damps,
        )
        bare.append(time.perf_counter() - t0)
    assert np.array_equal(r2.d.qpos, final_qpos), "the bare replay left the rollout's states"
    o, b = np.median(ours[1:]) / steps, np.median(bare[1:]) / steps
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kind = "planar" if a.planar else "3D"
    print(f"model: {kind}, timestep {cfg.timestep * 1e3:.1f} ms, {steps} steps, same states")
    print(f"bare mj_step:        {b * 1e6:7.1f} us/step")
    print(f"full rollout step:   {o * 1e6:7.1f} us/step")
    print(f"ratio full / bare:   {o / b:7.3f}   (target <= 1.15)")
    print(f"real-time factor:    {cfg.timestep / o:7.1f} x   (target >= 30 on one core, 3D)")
    print(f"peak RSS:            {rss:7.0f} MB  (target <= 400)")


if __name__ == "__main__":
    main()
