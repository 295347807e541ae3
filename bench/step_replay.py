"""Replay a recorded trajectory with bare mj_step, importing nothing but MuJoCo and numpy.

Run by `python -m bench.sim_speed --instructions` under valgrind's callgrind, which counts the
instructions executed inside mj_step: a measure of a physics setting's cost that a loaded
machine does not disturb (the timings do). `DIR/NAME.mjb` is the model, `DIR/NAME.npz` the
initial state and each step's applied forces and joint damping (bench.sim_speed writes both).

    python -m bench.step_replay DIR NAME
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np


def main() -> None:
    directory, name = sys.argv[1:3]
    m = mujoco.MjModel.from_binary_path(f"{directory}/{name}.mjb")
    t = np.load(f"{directory}/{name}.npz")
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = t["qpos"], t["qvel"]
    mujoco.mj_forward(m, d)
    d.qacc_warmstart[:] = t["warmstart"]
    for force, damping in zip(t["forces"], t["dampings"], strict=True):
        d.qfrc_applied[:] = force
        m.dof_damping[:] = damping
        mujoco.mj_step(m, d)
    if not np.array_equal(d.qpos, t["final_qpos"]):
        sys.exit(f"{name}: the replay left the recorded states")


if __name__ == "__main__":
    main()
