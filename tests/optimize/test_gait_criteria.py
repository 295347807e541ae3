"""The gait benchmark's criteria on recordings made up to have known answers."""

import numpy as np

from bench.gaits import flight_in_strides, mean_speed_last


def recording(speed, duration=20.0, airborne=()):
    time = np.arange(0.0, duration + 1e-9, 0.01)
    pos = [[[speed * t, 0.0, 1.0]] + [[0.0, 0.0, 0.0]] * 14 for t in time]
    names = ["pelvis"] + [f"body{i}" for i in range(14)]
    left = np.ones_like(time)
    right = np.ones_like(time)
    for t0, t1 in airborne:
        mask = (time >= t0) & (time < t1)
        left[mask] = 0
        right[mask] = 0
    return {
        "time": time.tolist(),
        "bodies": {"names": names, "pos": pos},
        "contact": {"left": left.tolist(), "right": right.tolist()},
    }


class Result:
    def __init__(self, trajectories, strikes):
        self.trajectories = trajectories
        self.events = {"heel_strikes": {"left": strikes, "right": []}}


def test_mean_speed_over_the_last_seconds():
    traj = recording(1.3)
    assert abs(mean_speed_last(traj, 10.0) - 1.3) < 1e-9


def test_flight_phase_in_every_stride_or_not():
    strikes = [1.0, 2.0, 3.0, 4.0]
    every = recording(3.0, airborne=[(1.5, 1.6), (2.5, 2.6), (3.5, 3.6)])
    assert flight_in_strides(Result(every, strikes)) == (3, 3)
    one_missing = recording(3.0, airborne=[(1.5, 1.6), (3.5, 3.6)])
    assert flight_in_strides(Result(one_missing, strikes)) == (2, 3)
    assert flight_in_strides(Result(every, [1.0])) == (0, 0)


def test_a_controller_replayed_on_a_later_revision_is_judged_on_its_complete_set() -> None:
    """A revision-3 walk replayed on revision 6 lacks the knee's stance-preparation gains
    (revision 5): the bounds check reads the values the rollout ran, inherited from K_sp and
    D_sp, instead of failing on the missing names."""
    from bench.gaits import human_checks_of
    from worker.optimize.library import load_controller
    from worker.sim import param_space, simulate

    c = load_controller("walk-1.25-rev3")
    assert "K_sp_knee" not in c.values
    config = c.config(duration=0.5, record=True).replace(model=6)
    result = simulate(dict(c.values), config)
    _, checks, bounds = human_checks_of(result, dict(c.values), config)
    complete = param_space(config).validate(c.values)
    assert complete["K_sp_knee"] == c.values["K_sp"]
    assert ("K_sp_knee" in bounds) == ("K_sp" in bounds)  # inherited, so on a bound with it
    assert checks[-1][0].startswith("free parameters on a bound")
