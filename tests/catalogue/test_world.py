"""catalogue/world.py: a run's world checked and filled in, its ranges the simulation's own (what
the check takes, SimConfig takes; the push bodies are the model's), and the one parser of a push
on a command line."""

from __future__ import annotations

import pytest

from catalogue import world as worlds
from catalogue.world import WorldError, check_world, parse_push, sim_fields


def test_a_world_is_checked_and_filled_in() -> None:
    world = {
        "pushes": [{"time": 1, "duration": 0.2, "force": [0, 50, 0]}],
        "slope_deg": -2,
        "terrain": {"roughness": 0.005},
        "motor_noise": 0.1,
    }
    assert check_world(world, durations=(3.0, 5.0)) == {
        "pushes": [
            {
                "time": 1.0,
                "duration": 0.2,
                "force": [0.0, 50.0, 0.0],
                "body": "torso",
                "frame": "heading",
            }
        ],
        "slope_deg": -2.0,
        "terrain": {"roughness": 0.005, "seed": 0},
        "motor_noise": 0.1,
    }
    assert check_world({}) == {} and check_world({"pushes": [], "slope_deg": None}) == {}
    assert sim_fields(check_world(world)) == {
        "pushes": check_world(world)["pushes"],
        "slope_deg": -2.0,
        "motor_noise": 0.1,
        "terrain_roughness": 0.005,
        "terrain_seed": 0,
    }
    assert sim_fields(None) == {} and sim_fields({}) == {}


@pytest.mark.parametrize(
    ("world", "durations", "field"),
    [
        (
            {"pushes": [{"time": 2.9, "duration": 1, "force": [1, 0, 0]}]},
            (3.0, 2.0),
            "world.pushes.0.time",
        ),
        ({"pushes": [{"time": 0, "duration": 1}]}, (), "world.pushes.0.force"),
        ({"pushes": {"time": 0}}, (), "world.pushes"),
        ({"terrain": 0.01}, (), "world.terrain"),
        ({"slope_deg": True}, (), "world.slope_deg"),
        ({"noise_seed": 1.5}, (), "world.noise_seed"),
    ],
)
def test_a_bad_world_names_the_field(world, durations, field) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(WorldError) as e:
        check_world(world, durations)
    assert e.value.field == field and str(e.value).startswith(f"{field}: ")


def test_the_ranges_are_the_simulations() -> None:
    sim = pytest.importorskip("worker.sim")

    # what the check takes at the ends of every range, the simulation takes
    ends = []
    for lo_or_hi in (0, 1):
        pick = {k: v[lo_or_hi] for k, v in {**worlds.WORLD_RANGES, **worlds.TERRAIN_RANGES}.items()}
        force = [0.0, 0.0, worlds.MAX_PUSH_FORCE_N * (1 if lo_or_hi else -1)]
        ends.append(
            {
                "pushes": [
                    {
                        "time": worlds.PUSH_TIME_RANGE_S[lo_or_hi] - lo_or_hi,
                        "duration": worlds.PUSH_DURATION_RANGE_S[lo_or_hi],
                        "force": force,
                        "body": worlds.PUSH_BODIES[-lo_or_hi],
                        "frame": worlds.PUSH_FRAMES[lo_or_hi],
                    }
                ],
                "slope_deg": pick["slope_deg"],
                "sensor_noise": pick["sensor_noise"],
                "motor_noise": pick["motor_noise"],
                "noise_seed": pick["noise_seed"],
                "terrain": {"roughness": pick["roughness"], "seed": pick["seed"]},
            }
        )
    for world in ends:
        config = sim.SimConfig(duration=60.0, **sim_fields(check_world(world, (60.0,))))
        assert config.slope_deg == world["slope_deg"]
        assert config.pushes[0].to_dict() == world["pushes"][0]
    # and past them neither takes it
    for field, value in [("slope_deg", 20.5), ("sensor_noise", 1.5), ("terrain_roughness", 0.04)]:
        with pytest.raises(sim.ConfigError):
            sim.SimConfig(**{field: value})


def test_a_push_on_the_command_line() -> None:
    assert parse_push("6, 0.1, 0, 100, 0") == {
        "time": 6.0,
        "duration": 0.1,
        "force": [0.0, 100.0, 0.0],
    }
    assert parse_push("0.5,0.2,-50,0,10,pelvis,world") == {
        "time": 0.5,
        "duration": 0.2,
        "force": [-50.0, 0.0, 10.0],
        "body": "pelvis",
        "frame": "world",
    }
    for bad in ("6,0.1,0,100", "6,0.1,0,100,0,torso,heading,more", "soon,0.1,0,0,0"):
        with pytest.raises(ValueError, match="^--push: expected"):
            parse_push(bad)
