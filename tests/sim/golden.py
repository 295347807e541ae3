"""The simulation's reference numbers, held so that a refactoring can prove itself bit-exact.

`python -m tests.sim.golden --write` re-records `tests/sim/data/golden.json` from the current
code; do that only for a change that is meant to change the simulation's results, and say so
in the commit. `tests/sim/test_golden.py` replays every case and compares every float by its
exact bits (float.hex).
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from worker.optimize.library import list_controllers, load_controller

GOLDEN = Path(__file__).parent / "data" / "golden.json"
#: Recorded signals added after the numbers were held: left out of the digests, so that a new
#: signal does not hide a change of the old ones (tests of their own cover the new ones).
NEW_TRAJECTORY_KEYS = {"com", "joint_moments_nm", "stop_torques_nm", "toe_spring_nm"}
NEW_CYCLE_SIGNALS = {
    "hip_moment_nm_kg",
    "knee_moment_nm_kg",
    "ankle_moment_nm_kg",
    "com_z_m",
    "hip_flexion_lab_deg",
    "pelvis_tilt_lab_deg",
}


def cases() -> list[tuple[str, str, dict]]:
    """(case id, controller name, SimConfig changes): every shipped controller over 20 s,
    walk-1.25 / planar-walk-1.25 under every effort and objective over 3 s, one recorded, and
    revision 6 on two slopes."""
    out = [(p.stem, p.stem, {"duration": 20.0}) for p in list_controllers()]
    for name in ("walk-1.25", "planar-walk-1.25"):
        for effort in ("metabolic", "activation", "torque"):
            for objective in ("paper", "bootstrap", "paced"):
                out.append(
                    (
                        f"{name}/{effort}/{objective}",
                        name,
                        {"duration": 3.0, "effort": effort, "objective": objective},
                    )
                )
    out.append(("walk-1.25/record", "walk-1.25", {"duration": 2.0, "record": True}))
    # revision 6 on slopes, where it parts from revision 5: one ahead, one from the start
    for case, changes in (
        ("slope+4-ahead", {"duration": 6.0, "slope_deg": 4.0, "slope_start_m": 3.0}),
        ("slope-4", {"duration": 3.0, "slope_deg": -4.0}),
    ):
        out.append(
            (f"walk-1.25-rev5-knee/rev6/{case}", "walk-1.25-rev5-knee", {**changes, "model": 6})
        )
    return out


def _exact(x):
    """Floats as their exact hex form, recursively; other values as they are."""
    if isinstance(x, float):
        return x.hex()
    if isinstance(x, dict):
        return {k: _exact(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_exact(v) for v in x]
    return x


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def run_case(controller: str, changes: dict) -> dict:
    from worker.sim import simulate

    c = load_controller(controller)
    config = c.config().replace(**changes)
    r = simulate(c.values, config)
    out = {
        "cost": _exact(float(r.cost)),
        "breakdown": _exact(r.breakdown),
        "metrics": _exact(r.metrics),
        "events": _digest(_exact(r.events)),
    }
    if r.trajectories is not None:
        traj = {k: v for k, v in r.trajectories.items() if k not in NEW_TRAJECTORY_KEYS}
        out["trajectories"] = _digest(traj)
        cycle = {
            side: {k: v for k, v in entry.items() if k not in NEW_CYCLE_SIGNALS}
            for side, entry in r.gait_cycle.items()
        }
        out["gait_cycle"] = _digest(
            json.loads(json.dumps(cycle, default=lambda a: np.asarray(a).tolist()))
        )
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="re-record the reference numbers")
    args = ap.parse_args(argv)
    got = {cid: run_case(name, changes) for cid, name, changes in cases()}
    if args.write:
        GOLDEN.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(got)} cases to {GOLDEN}")
        return
    held = json.loads(GOLDEN.read_text())
    bad = [cid for cid in got if held.get(cid) != got[cid]]
    print("all bit-identical" if not bad else f"differ: {', '.join(bad)}")


if __name__ == "__main__":
    main()
