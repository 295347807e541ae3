"""Which parts of the foot carry a gait's stance: the heel, the ball, the toes, or which of them.

    python -m bench.foot_contact [--duration 20] NAME_OR_FILE ...

Each controller is replayed (on the model revision it names) with its recording, and every
100 Hz sample in which a foot carries weight (vertical GRF above 3 % of body weight, after the
first second) is classed by the contact points touching the floor: heel (H), ball (B), toes
(T), from the recorded poses of the foot and toe bodies and the model's contact geometry (a
point touches while its lowest point is within `TOUCH_M` of the floor). The paper's K_foot
charges every 10 ms a foot spends on one point alone, so "H" (heel strike) and "T" / "B" (the
foot on its toe box or its ball alone) are what it charges; "BT" is a person's push-off, the
heel up and the foot rolled over the ball onto the toes. Also printed: the foot term of the
cost and the toes' extension in stance (5th, 50th, 95th percentiles), the load on the toes' hard
range (Table 2's 0–30°: the share of loaded samples it pushes back in, and its mean torque then),
and the toe spring's positive power (the recorded spring, k_p,toe θ or from revision 7 on its
windlass' stiffer one, and the servo's damping, from the 100 Hz recording: what revisions 2 and 3
charge, at 25 % efficiency, as if a muscle did it).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np

from worker.optimize.library import controller_path, load_controller

TOUCH_M = 0.003  # a contact point's lowest point this near the floor touches it [m]
LOADED_BW = 0.03  # a foot carries weight above this vertical GRF [body weights]
SETTLE_S = 1.0
POINTS = (("H", "heel"), ("B", "ball"), ("T", "toe"))


def _rot(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def lowest_points(model: mujoco.MjModel, trajectories: dict, side: str) -> np.ndarray:
    """(samples, 3): the height of the heel's, the ball's and the toe box's lowest point."""
    bodies = trajectories["bodies"]
    names = list(bodies["names"])
    pos = np.asarray(bodies["pos"])
    quat = np.asarray(bodies["quat"])
    out = np.empty((len(pos), len(POINTS)))
    for k, (_, part) in enumerate(POINTS):
        g = model.geom(f"{part}_{side[0]}")
        b = names.index(model.body(int(g.bodyid[0])).name)
        for i in range(len(pos)):
            rot = _rot(quat[i, b])
            centre = pos[i, b] + rot @ g.pos
            if g.type[0] == mujoco.mjtGeom.mjGEOM_BOX:
                half = g.size
                corners = [
                    centre + rot @ (half * np.array([sx, sy, sz]))
                    for sx in (-1, 1)
                    for sy in (-1, 1)
                    for sz in (-1, 1)
                ]
                out[i, k] = min(c[2] for c in corners)
            else:  # a capsule along the lateral axis: its lowest line
                out[i, k] = centre[2] - g.size[0]
    return out


def stance_contacts(model: mujoco.MjModel, result) -> dict[str, float]:
    """{"H": share, "BT": share, ...} of the loaded samples of both feet, by touching points."""
    tr = result.trajectories
    t = np.asarray(tr["time"])
    counts: Counter[str] = Counter()
    for side in ("left", "right"):
        loaded = (np.asarray(tr["grf_bw"][f"{side}_vertical"]) > LOADED_BW) & (t >= SETTLE_S)
        heights = lowest_points(model, tr, side)
        for i in np.flatnonzero(loaded):
            key = "".join(c for (c, _), h in zip(POINTS, heights[i], strict=True) if h < TOUCH_M)
            counts[key or "none"] += 1
    total = sum(counts.values())
    return {k: v / total for k, v in sorted(counts.items())} if total else {}


def report(path: Path, duration: float) -> str:
    from worker.sim import simulate
    from worker.sim.body import build_model

    controller = load_controller(path)
    config = controller.config(duration=duration, record=True)
    result = simulate(dict(controller.values), config)
    model = build_model(config.stature, config.mass, config.planar, config.model)
    shares = stance_contacts(model, result)
    tr = result.trajectories
    t = np.asarray(tr["time"])
    toe = np.concatenate(
        [
            np.asarray(tr["joint_angles_deg"][f"toe_extension_{s}"])[
                (np.asarray(tr["grf_bw"][f"{side}_vertical"]) > LOADED_BW) & (t >= SETTLE_S)
            ]
            for s, side in (("l", "left"), ("r", "right"))
        ]
    )
    pct = np.percentile(toe, [5, 50, 95]) if toe.size else [np.nan] * 3
    range_load, spring_w = toe_loads(tr)
    single = sum(v for k, v in shares.items() if len(k) == 1)
    return (
        f"{controller.name} (model {config.model}): stance on "
        + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items())
        + f"; one point alone {100 * single:.0f} %; foot term {result.breakdown.get('foot', 0):.2f}"
        + f"; toes' extension {pct[0]:.0f}° / {pct[1]:.0f}° / {pct[2]:.0f}°"
        + f"; toes' range loaded {100 * range_load[0]:.0f} % of loaded samples at "
        f"{range_load[1]:.1f} N·m; toe spring's positive power {spring_w:.1f} W"
    )


def toe_loads(trajectories: dict) -> tuple[tuple[float, float], float]:
    """((share of loaded samples with the toes' range pushing back, its mean |torque| then),
    the toe springs' mean positive power in W, both feet, after the first second)."""
    from worker.sim.servos import TOE_DAMPING

    t = np.asarray(trajectories["time"])
    hard = trajectories.get("stop_torques_nm", {}).get("hard", {})
    pushing, power = [], 0.0
    after = t >= SETTLE_S
    for s, side in (("l", "left"), ("r", "right")):
        loaded = (np.asarray(trajectories["grf_bw"][f"{side}_vertical"]) > LOADED_BW) & after
        if f"toe_extension_{s}" in hard:
            pushing.append(np.abs(np.asarray(hard[f"toe_extension_{s}"]))[loaded])
        q = np.radians(np.asarray(trajectories["joint_angles_deg"][f"toe_extension_{s}"]))
        dq = np.gradient(q, t)
        # the spring as applied (stiffer under load from the windlass' revision 7 on)
        tau = np.asarray(trajectories["toe_spring_nm"][f"toe_extension_{s}"]) - TOE_DAMPING * dq
        power += float(np.mean(np.maximum(0.0, tau * dq)[after]))
    load = np.concatenate(pushing) if pushing else np.zeros(0)
    on = load > 0.5
    share = float(on.mean()) if load.size else 0.0
    return (share, float(load[on].mean()) if on.any() else 0.0), power


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.foot_contact")
    parser.add_argument("controllers", nargs="+", help="names or files")
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args(argv)
    for name in args.controllers:
        print(report(controller_path(name), args.duration), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
