"""Warm starts from presets, files, run directories and the planar model."""

import json

import pytest

from worker.optimize import Optimization, OptimizerSettings
from worker.optimize.warmstart import WarmStartError, adapt_values, load_parameter_set
from worker.sim import PRESETS, param_space


def test_planar_values_start_a_3d_run():
    planar = param_space(PRESETS["planar-walk-1.25"].config)
    space3d = param_space(PRESETS["walk-1.25"].config)
    only3d = [n for n in space3d.names if n not in planar.names]
    assert only3d, "the planar space should lack some 3D parameters"
    tuned = {n: v for n, v in planar.initial.items()}
    tuned["G_SOL"] = 1.7
    warm = adapt_values(tuned, space3d)
    assert warm.values["G_SOL"] == 1.7
    assert warm.defaulted == only3d
    for name in only3d:
        assert warm.values[name] == space3d.initial[name]
    opt = Optimization.create(
        PRESETS["walk-1.25"].config, OptimizerSettings(popsize=4), start=warm.values
    )
    assert opt.to_values(opt.mean_z)["G_SOL"] == pytest.approx(1.7)


def test_parameter_sets_from_preset_file_and_run_directory(tmp_path):
    preset = load_parameter_set("run-3.0")
    assert preset.values == dict(param_space(PRESETS["run-3.0"].config).initial)

    flat = tmp_path / "flat.json"
    flat.write_text(json.dumps({"G_SOL": 1.5, "G_GAS": 1.0}))
    assert load_parameter_set(str(flat)).values == {"G_SOL": 1.5, "G_GAS": 1.0}

    run = tmp_path / "run"
    run.mkdir()
    (run / "best.json").write_text(
        json.dumps({"name": "x", "values": {"G_VAS": 2.0}, "metadata": {"preset": "walk-1.25"}})
    )
    loaded = load_parameter_set(str(run))
    assert loaded.values == {"G_VAS": 2.0}
    assert loaded.metadata["preset"] == "walk-1.25"


def test_bad_parameter_sets(tmp_path):
    with pytest.raises(WarmStartError, match="no preset"):
        load_parameter_set(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"G_SOL": "high"}))
    with pytest.raises(WarmStartError, match="G_SOL"):
        load_parameter_set(str(bad))
    with pytest.raises(WarmStartError, match="shares no parameter"):
        adapt_values({"nothing": 1.0}, param_space(PRESETS["walk-1.25"].config))


def test_out_of_bounds_values_are_clipped():
    space = param_space(PRESETS["walk-1.25"].config)
    warm = adapt_values({"G_SOL": 1e6}, space)
    assert warm.values["G_SOL"] == space.upper["G_SOL"]
