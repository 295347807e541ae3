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
