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


def test_a_controller_file_replays_in_its_own_configuration(tmp_path):
    from worker.sim.cli import _values_and_config

    # a revision-3 walk made with a what-if body: no --preset replays its model, body and speed
    controller = {
        "values": {"G_SOL": 1.3},
        "metadata": {"preset": "walk-1.25", "model": 3, "target_speed": 1.4, "mass": 60.0},
    }
    path = tmp_path / "c.json"
    path.write_text(json.dumps(controller))
    values, config = _values_and_config(path, None)
    assert values == {"G_SOL": 1.3}
    assert (config.model, config.target_speed, config.mass) == (3, 1.4, 60.0)
    # another preset: its task, on the controller's model revision
    _, other = _values_and_config(path, "walk-1.5")
    assert (other.model, other.target_speed, other.mass) == (3, 1.5, 72.0)
    # a bare parameter set replays in the preset's
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"G_SOL": 1.3}))
    assert _values_and_config(bare, None)[1].model == 1


def test_simulate_replays_a_library_controller_on_its_model(capsys):
    # walk-1.25-rev3 (model 3) falls within 2 s on model 1: replayed as stored, it walks
    args = ["--params", "data/controllers/walk-1.25-rev3.json", "--duration", "2.5", "--json"]
    assert simulate_main(args) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["fell"] is False
    assert simulate_main([*args, "--model", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["fell"] is True


def test_simulate_bad_params_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert simulate_main(["--params", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("gaitlab simulate: --params:")
    assert simulate_main(["--params", str(tmp_path / "missing.json")]) == 2
    assert "no such controller file" in capsys.readouterr().err
