"""`gaitlab submit`'s world flags against a real server (tests/service/test_cli.py's): the
pushes, slope, uneven ground and noise a run is optimized in; a malformed flag is a one-line
usage error (exit 2), a value the API refuses a one-line error naming its field (exit 1)."""

from __future__ import annotations

import json

import pytest

from backend import cli
from backend.client import Client

from .test_cli import env, one_line_error, server  # noqa: F401  (fixtures)


def submitted(url: str, token: str, capsys: pytest.CaptureFixture[str]) -> dict:
    run_id = int(capsys.readouterr().out.strip())
    with Client(url, token) as api:
        return dict(api.run(run_id)["config"])


def test_submit_a_run_in_a_world(server, capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]  # noqa: F811
    url, token = server
    common = ["--url", url, "--token", token, "--preset", "planar-walk-1.25"]
    flags = [
        "--push",
        "0.3,0.1,100,0,0",
        "--push",
        "0.6, 0.2, 0, 0, -50, pelvis, world",
        "--slope",
        "-3",
        "--slope-start",
        "4",
        "--terrain-roughness",
        "0.01",
        "--terrain-seed",
        "4",
        "--sensor-noise",
        "0.02",
        "--motor-noise",
        "0.05",
        "--noise-seed",
        "9",
    ]
    assert cli.main(["submit", *flags, *common]) == 0
    assert submitted(url, token, capsys)["world"] == {
        "pushes": [
            {
                "time": 0.3,
                "duration": 0.1,
                "force": [100.0, 0.0, 0.0],
                "body": "torso",
                "frame": "heading",
            },
            {
                "time": 0.6,
                "duration": 0.2,
                "force": [0.0, 0.0, -50.0],
                "body": "pelvis",
                "frame": "world",
            },
        ],
        "slope_deg": -3.0,
        "slope_start_m": 4.0,
        "terrain": {"roughness": 0.01, "seed": 4},
        "sensor_noise": 0.02,
        "motor_noise": 0.05,
        "noise_seed": 9,
    }
    # a flag replaces that field of a file's world, the others stay
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"world": {"slope_deg": 2, "motor_noise": 0.1}}))
    assert cli.main(["submit", "--file", str(path), "--slope", "5", *common]) == 0
    assert submitted(url, token, capsys)["world"] == {"slope_deg": 5.0, "motor_noise": 0.1}


@pytest.mark.parametrize(
    ("flags", "code", "names"),
    [
        (["--push", "0.3,0.1,100"], 2, "--push: expected TIME,DURATION,FX,FY,FZ"),
        (["--push", "0.3,0.1,nan,0,0"], 2, "--push: expected finite numbers"),
        (["--slope", "steep"], 2, "--slope"),
        (["--slope", "inf"], 2, "--slope"),
        (["--terrain-seed", "3"], 2, "--terrain-seed: give --terrain-roughness too"),
        (["--noise-seed", "-1"], 2, "--noise-seed"),
        (["--push=-0.5,0.1,100,0,0"], 1, "world.pushes.0.time: a push in the past"),
        (["--push", "12,0.1,100,0,0"], 1, "world.pushes.0.time: 12 s is not before the end"),
        (["--push", "0.3,0,100,0,0"], 1, "world.pushes.0.duration"),
        (["--push", "0.3,0.1,9000,0,0"], 1, "world.pushes.0.force"),
        (["--push", "0.3,0.1,100,0,0,tail"], 1, "world.pushes.0.body"),
        (["--slope", "35"], 1, "world.slope_deg"),
        (["--slope", "3", "--slope-start", "-1"], 1, "world.slope_start_m: a slope cannot start"),
        (["--slope-start", "2"], 1, "world.slope_start_m: where a slope starts needs a slope_deg"),
        (["--terrain-roughness", "-0.01"], 1, "world.terrain.roughness"),
        (["--sensor-noise", "-0.1"], 1, "world.sensor_noise"),
    ],
)
def test_a_bad_world_flag_is_one_line_and_non_zero(server, capsys, flags, code, names) -> None:  # type: ignore[no-untyped-def]  # noqa: F811
    url, token = server
    argv = ["submit", "--preset", "planar-walk-1.25", *flags, "--url", url, "--token", token]
    assert cli.main(argv) == code
    assert names in one_line_error(capsys)
    with Client(url, token) as api:
        assert api.runs()["total"] == 0
