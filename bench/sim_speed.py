"""Simulation speed, from one run on the same model and states.

Prints: the full rollout's time per step (muscles, controller, objective and mj_step, all in the
compiled loop) divided by bare mj_step's on the same model replaying the same states; simulated
seconds per wall-clock second on one core; and the peak resident memory of this process after
evaluating rollouts.

    python -m bench.sim_speed [--planar] [--seconds 5]
"""

from __future__ import annotations

import argparse
import resource
import time

import mujoco
import numpy as np

from worker.sim import SimConfig, param_space
from worker.sim.rollout import Rollout


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--planar", action="store_true")
    p.add_argument("--seconds", type=float, default=3.0, help="simulated time per rollout")
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    cfg = SimConfig(planar=a.planar, duration=a.seconds, stop_on_fall=False)
    values = param_space(cfg).initial
    Rollout(values, cfg.replace(duration=0.05)).run()  # compile

    ours, bare, steps = [], [], 0
    for _ in range(a.repeats):
        ro = Rollout(values, cfg)
        # the states this rollout passes through, to replay with bare mj_step
        snaps = []
        t0 = time.perf_counter()
        chunk = 100
        while not ro.done:
            snaps.append((ro.d.qpos.copy(), ro.d.qvel.copy(), ro.d.qfrc_applied.copy()))
            ro.advance(chunk)
        ours.append(time.perf_counter() - t0)
        n = int(ro.S[0] / cfg.timestep + 0.5)
        steps = n
        m, d = ro.m, mujoco.MjData(ro.m)
        t0 = time.perf_counter()
        for q, v, f in snaps:
            d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, f
            for _ in range(chunk):
                mujoco.mj_step(m, d)
        bare.append(time.perf_counter() - t0)
    o, b = np.median(ours) / steps, np.median(bare) / steps
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kind = "planar" if a.planar else "3D"
    print(f"model: {kind}, timestep {cfg.timestep * 1e3:.1f} ms, {steps} steps per rollout")
    print(f"bare mj_step:        {b * 1e6:7.1f} us/step")
    print(f"full rollout step:   {o * 1e6:7.1f} us/step")
    print(f"ratio full / bare:   {o / b:7.3f}   (target <= 1.15)")
    print(f"real-time factor:    {cfg.timestep / o:7.1f} x   (target >= 30 on one core, 3D)")
    print(f"peak RSS:            {rss:7.0f} MB  (target <= 400)")


if __name__ == "__main__":
    main()
