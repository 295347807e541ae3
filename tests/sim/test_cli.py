"""The simulation's command-line entry points."""

import json

import mujoco

from worker.sim.cli import model_main, simulate_main


def test_simulate_prints_json(capsys):
    assert simulate_main(["--preset", "planar-walk-1.25", "--duration", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["breakdown"]) >= {"effort", "fall", "vel"}
    assert out["metrics"]["duration_s"] > 0


def test_simulate_records(tmp_path, capsys):
    rec = tmp_path / "rec.json"
    assert (
        simulate_main(["--preset", "planar-walk-1.25", "--duration", "0.2", "--record", str(rec)])
        == 0
    )
    data = json.loads(rec.read_text())
    assert len(data["trajectories"]["time"]) >= 20
    assert "cost" in capsys.readouterr().out


def test_simulate_bad_input_is_one_line(capsys):
    assert simulate_main(["--preset", "walk-9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--preset" in err
    assert simulate_main(["--preset", "walk-1.25", "--duration", "-1"]) == 2
    assert "duration" in capsys.readouterr().err


def test_model_export(tmp_path):
    out = tmp_path / "model.xml"
    assert model_main(["export", "--out", str(out)]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).nv == 36
