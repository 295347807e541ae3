"""The gait library's criteria: replay every shipped controller for 20 s and judge it.

    python -m bench.gaits [--duration 20] [--model N] [--markdown] [--human] [NAME_OR_FILE ...]

Criteria: the model does not fall; its mean speed over the last 10 s is within
±0.1 m/s of the target; running gaits also have a flight phase (no foot on the ground) in every
stride. Then the human-likeness figures (worker/sim/humanlike.py) and the human-like criteria
(bands, cadence and stride, the stance knee, filtered GRF, energy, COM excursion, no free
parameter on a bound), and the torque each joint stop carries in stance. Prints each criterion
with its number and PASS/FAIL; exits 1 if any controller fails (with --human, also the
human-like criteria).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from catalogue.bodies import MODELS
from worker.optimize.library import (
    ControllerError,
    controller_path,
    list_controllers,
    load_controller,
    validate_controller,
)

SPEED_TOLERANCE = 0.1  # m/s
SPEED_WINDOW_S = 10.0


def pelvis_x(trajectories: dict[str, Any]) -> np.ndarray:
    bodies = trajectories["bodies"]
    index = list(bodies["names"]).index("pelvis")
    return np.array([sample[index][0] for sample in bodies["pos"]], dtype=float)


def mean_speed_last(trajectories: dict[str, Any], window_s: float) -> float:
    """Forward pelvis displacement over the last ``window_s`` seconds, divided by the time."""
    time = np.asarray(trajectories["time"], dtype=float)
    x = pelvis_x(trajectories)
    start = int(np.searchsorted(time, time[-1] - window_s))
    return float((x[-1] - x[start]) / (time[-1] - time[start]))


def flight_in_strides(result: Any) -> tuple[int, int]:
    """(strides with a flight phase, complete strides), strides from left heel strike to the
    next; a flight phase is a sample with neither foot in contact."""
    traj = result.trajectories
    time = np.asarray(traj["time"], dtype=float)
    airborne = (np.asarray(traj["contact"]["left"]) == 0) & (
        np.asarray(traj["contact"]["right"]) == 0
    )
    strikes = sorted(result.events["heel_strikes"]["left"])
    with_flight = 0
    for t0, t1 in zip(strikes, strikes[1:], strict=False):
        window = (time >= t0) & (time < t1)
        with_flight += int(bool(np.any(airborne[window])))
    return with_flight, max(len(strikes) - 1, 0)


ROWS: list[str] = []  # the library table, one Markdown row per judged controller
HUMAN_ROWS: list[str] = []  # the human-likeness table
HUMAN_STRICT = [False]  # --human: the human-like criteria count toward PASS


def _f(x: Any, spec: str = ".2f") -> str:
    return "–" if x is None else format(x, spec)


def walk_checks(result: Any, config: Any, duration: float) -> tuple[list[tuple[str, bool]], float]:
    """The 20 s check of a recorded rollout of `duration` s, each as (what was measured,
    passed): no fall; the mean speed over the last 10 s within ±0.1 m/s of the target; a
    running gait's flight phase in every stride. And that speed."""
    metrics = result.metrics
    target = float(config.target_speed)
    checks: list[tuple[str, bool]] = []
    fall = metrics.get("fall_time")
    checks.append(
        (
            f"no fall in {duration:g} s: {'none' if fall is None else f'fell at {fall:.2f} s'}",
            fall is None,
        )
    )
    speed = mean_speed_last(result.trajectories, SPEED_WINDOW_S)
    checks.append(
        (
            f"mean speed over the last {SPEED_WINDOW_S:g} s: {speed:.3f} m/s "
            f"(target {target:.2f} ± {SPEED_TOLERANCE})",
            abs(speed - target) <= SPEED_TOLERANCE,
        )
    )
    if config.gait == "run":
        flights, strides = flight_in_strides(result)
        checks.append(
            (f"flight phase in {flights}/{strides} strides", strides > 0 and flights == strides)
        )
    return checks, speed


def human_checks_of(
    result: Any, values: dict[str, float], config: Any
) -> tuple[dict[str, Any], list[tuple[str, bool]], list[str]]:
    """The human-likeness figures of a recorded rollout, the human-like criteria
    (worker/sim/humanlike.py `criteria`, and no free parameter on a bound) each as (what was
    measured, passed), and the free parameters on a bound."""
    from worker.sim import humanlike, param_space

    human = result.human or {}
    checks = humanlike.criteria(human, config.gait, float(config.target_speed))
    space = param_space(config)
    bounds = humanlike.gains_on_bounds(values, space)
    floors = humanlike.gains_on_bounds(values, space, floors=True)
    checks.append(
        (
            f"free parameters on a bound: {', '.join(bounds) if bounds else 'none'}"
            + (
                f" (terms turned off, at 0 or the excitation minimum: {', '.join(floors)})"
                if floors
                else ""
            ),
            not bounds,
        )
    )
    return human, checks, bounds


def judge(path: Path, duration: float, model: int | None = None) -> bool:
    from worker.sim import simulate

    try:
        controller = load_controller(path)
        validate_controller(controller)
    except ControllerError as exc:
        print(f"{path.name}: FAIL (does not load: {exc})")
        return False
    config = controller.config(duration=duration, record=True)
    if model is not None:
        config = config.replace(model=model)
    result = simulate(dict(controller.values), config)
    metrics = result.metrics
    label = controller.name + (" (planar)" if controller.planar else "")
    target = float(config.target_speed)
    fall = metrics.get("fall_time")
    checks, speed = walk_checks(result, config, duration)
    ok = all(passed for _, passed in checks)
    human, human_checks, bounds = human_checks_of(result, controller.values, config)
    human_ok = all(passed for _, passed in human_checks)
    meta = controller.metadata
    wall = meta.get("total_wall_time_s", meta.get("wall_time_s"))
    optimized = (
        f"optimized in {wall / 60:.1f} min ({meta.get('generations')} generations of "
        f"{meta.get('popsize')}, effort {meta.get('effort', config.effort)})"
        if isinstance(wall, int | float)
        else "optimization time not recorded"
    )
    print(
        f"{label}: {'PASS' if ok else 'FAIL'}  (cost {result.cost:.2f}, "
        f"{metrics.get('steps')} steps, stride {metrics.get('stride_length_m')} m)"
    )
    print(f"  {optimized}")
    for text, passed in checks:
        print(f"  [{'PASS' if passed else 'FAIL'}] {text}")
    print(
        f"  human-likeness score {human.get('score', 0):.0f}/100, model revision {config.model}; "
        f"criteria: {'PASS' if human_ok else 'FAIL'}"
    )
    for text, passed in human_checks:
        print(f"  [{'PASS' if passed else 'FAIL'}] {text}")
    stops = human.get("stops_in_stance_nm") or {}
    if stops:
        print(
            "  stops in stance (mean |torque|, soft / hard): "
            + ", ".join(f"{j} {v['soft']:.1f} / {v['hard']:.1f} N·m" for j, v in stops.items())
        )
    cov = human.get("band_coverage") or {}
    HUMAN_ROWS.append(
        f"| {controller.name} | {config.model} | {human.get('score', 0):.0f} | "
        + " / ".join(
            "–" if cov.get(j) is None else f"{100 * cov[j]:.0f}" for j in ("hip", "knee", "ankle")
        )
        + f" | {_f(human.get('cadence_steps_per_min'), '.0f')} | {_f(human.get('stride_length_m'))} m"
        f" | {_f(human.get('stance_knee_flexion_min_deg'), '.1f')}° / "
        f"{_f(human.get('stance_knee_flexion_peak_deg'), '.1f')}° | "
        f"{_f(human.get('peak_grf_filtered_bw'))} BW | "
        f"{_f(None if human.get('com_vertical_excursion_m') is None else 100 * human['com_vertical_excursion_m'], '.1f')} cm | "
        f"{_f(human.get('cost_of_transport'), '.1f')} | {len(bounds)} | {'PASS' if human_ok else 'FAIL'} |"
    )
    if HUMAN_STRICT[0]:
        ok = ok and human_ok
    made = f"{wall / 60:.0f} min" if isinstance(wall, int | float) else "–"
    flight = ""
    if config.gait == "run":
        flights, strides = flight_in_strides(result)
        flight = f", flight {flights}/{strides}"
    ROWS.append(
        f"| [{controller.name}](docs/gaits/{controller.name}.md) | "
        f"{'planar' if controller.planar else '3D'} | {config.effort} | "
        f"{'no fall' if fall is None else f'fell at {fall:.1f} s'}{flight}, "
        f"{'PASS' if ok else 'FAIL'} | {speed:.2f} m/s (target {target:g}) | "
        f"{metrics.get('stride_length_m', 0):.2f} m / {metrics.get('stride_frequency_hz', 0):.2f} Hz"
        f" | {metrics.get('cost_of_transport', 0):.1f} | {made} |"
    )
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.gaits")
    parser.add_argument("controllers", nargs="*", help="names or files (default: the library)")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument(
        "--model",
        type=int,
        choices=MODELS,
        help="replay on this model revision instead of the one each controller was made on",
    )
    parser.add_argument(
        "--markdown", action="store_true", help="also print the library table in Markdown"
    )
    parser.add_argument(
        "--human",
        action="store_true",
        help="the human-like criteria (bands, cadence, stride, knee, GRF, energy, bounds) count",
    )
    args = parser.parse_args(argv)
    HUMAN_STRICT[0] = args.human
    paths = [controller_path(c) for c in args.controllers] or list_controllers()
    if not paths:
        print("no controllers in data/controllers/")
        return 1
    results = [judge(path, args.duration, args.model) for path in paths]
    print(f"{sum(results)}/{len(results)} controllers pass")
    if args.markdown:
        print(
            "| controller | model | effort | 20 s check | speed, last 10 s | "
            "stride length / frequency | cost of transport [J/(kg·m)] | made in |"
        )
        print("|---|---|---|---|---|---|---|---|")
        print("\n".join(ROWS))
        print()
        print(
            "| controller | model | human-likeness | hip / knee / ankle in band [%] | cadence "
            "[steps/min] | stride | stance knee min / peak | peak GRF, 15 Hz | COM excursion | "
            "CoT | free parameters on a bound | human-like criteria |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        print("\n".join(HUMAN_ROWS))
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
