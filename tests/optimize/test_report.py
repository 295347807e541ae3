"""Gait report figures and tables."""

import numpy as np
import pytest

from worker.optimize.library import Controller
from worker.optimize.report import (
    BANDS_CITATION,
    MUSCLES,
    ReportError,
    load_bands,
    metrics_table,
    write_report,
)


def test_reference_bands_load():
    bands = load_bands()
    for variable in (
        "hip_flexion_deg",
        "knee_flexion_deg",
        "ankle_dorsiflexion_deg",
        "grf_vertical_bw",
    ):
        band = bands[variable]
        assert len(band["percent"]) == 101
        assert np.all(band["min"] <= band["mean"]) and np.all(band["mean"] <= band["max"])
    assert bands["knee_flexion_deg"]["mean"].max() > 50  # swing knee flexion, in degrees


def test_bad_band_file(tmp_path):
    path = tmp_path / "bands.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ReportError, match="gait_cycle_percent"):
        load_bands(path)


class FakeResult:
    """A recorded rollout's gait-cycle averages, built from the human band's means."""

    def __init__(self):
        bands = load_bands()
        side = {
            name: {"mean": list(bands[name]["mean"]), "sd": [2.0] * 101}
            for name in (
                "hip_flexion_deg",
                "knee_flexion_deg",
                "ankle_dorsiflexion_deg",
                "grf_vertical_bw",
            )
        }
        for muscle in MUSCLES:
            side[f"activation_{muscle}"] = {
                "mean": list(np.linspace(0.1, 0.5, 101)),
                "sd": [0.05] * 101,
            }
        self.gait_cycle = {"left": {**side, "strides": 7}, "right": {**side, "strides": 6}}
        self.metrics = {
            "mean_speed": 1.24,
            "stride_length_m": 1.31,
            "stride_frequency_hz": 0.95,
            "cost_of_transport": 3.4,
            "peak_grf_bw": 1.2,
            "fall_time": None,
        }


def test_report_writes_figures_and_a_table(tmp_path):
    from worker.sim import PRESETS, param_space

    config = PRESETS["walk-1.25"].config
    controller = Controller(
        "walk-1.25",
        dict(param_space(config).initial),
        {"preset": "walk-1.25", "seed": 1, "command": "gaitlab optimize"},
    )
    report = write_report(controller, tmp_path, result=FakeResult())
    text = report.read_text()
    for figure in ("joint_angles.png", "grf_vertical.png", "activations.png"):
        png = tmp_path / "walk-1.25" / figure
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"walk-1.25/{figure}" in text
    assert "| speed [m/s] | 1.24 | preferred 1.24 ± 0.17 |" in text
    assert "Bovi et al. 2011" in text and "7 (left) and 6 (right)" in text


def test_report_names_the_held_parameters_with_their_values(tmp_path):
    from worker.sim import PRESETS, param_space

    values = dict(param_space(PRESETS["walk-1.25"].config).initial)
    values["knee_target_sp"] = 0.14
    meta = {"preset": "walk-1.25", "held": ["knee_target_sp"]}
    text = write_report(Controller("walk-1.25", values, meta), tmp_path, result=FakeResult())
    assert "| held at their starting values | knee_target_sp = 0.14 |" in text.read_text()
    unheld = write_report(
        Controller("walk-1.25", values, {"preset": "walk-1.25"}), tmp_path, result=FakeResult()
    )
    assert "held at" not in unheld.read_text()


def test_report_needs_strides(tmp_path):
    result = FakeResult()
    result.gait_cycle = {"left": {"strides": 0}, "right": {"strides": 0}}
    controller = Controller("walk-1.25", {}, {"preset": "walk-1.25"})
    with pytest.raises(ReportError, match="no complete stride"):
        write_report(controller, tmp_path, result=result)


def test_speed_of_the_second_half_when_known():
    table = metrics_table({"mean_speed": 1.1, "speed_last_half": 1.26}, "walk", 1.25)
    assert "| speed [m/s] | 1.26 (second half; whole rollout 1.10) |" in table


def test_the_grf_row_compares_the_filtered_peak_with_the_filtered_human_data():
    table = metrics_table({"peak_grf_bw": 1.72}, "walk", 1.25, filtered_grf=1.37)
    assert "| peak vertical GRF [BW] | 1.37 (15 Hz low-pass; 10 ms peak 1.72) |" in table
    assert "| peak vertical GRF [BW] | 1.72 |" in metrics_table({"peak_grf_bw": 1.72}, "walk", 1.25)


def test_running_table_uses_running_figures():
    table = metrics_table({"mean_speed": 3.0, "cost_of_transport": 4.9}, "run", 3.0)
    assert "net ≈ 4.2" in table and "Margaria" in table
    assert "Kowalsky" not in table
    assert BANDS_CITATION.startswith("Bovi")


def test_report_command_writes_the_report(tmp_path, monkeypatch, capsys):
    import json

    import worker.sim
    from worker.optimize.report import report_main

    space = worker.sim.param_space(worker.sim.PRESETS["walk-1.25"].config)
    path = tmp_path / "walk-1.25.json"
    path.write_text(
        json.dumps(
            {
                "name": "walk-1.25",
                "values": dict(space.initial),
                "metadata": {"preset": "walk-1.25", "duration": 10.0},
            }
        )
    )
    seen = {}

    def recorded(values, config):
        seen["config"] = config
        return FakeResult()

    monkeypatch.setattr(worker.sim, "simulate", recorded)
    assert report_main([str(path), "--out", str(tmp_path / "gaits"), "--duration", "12"]) == 0
    assert seen["config"].record and seen["config"].duration == 12.0
    report = tmp_path / "gaits" / "walk-1.25.md"
    assert capsys.readouterr().out.strip() == str(report)
    assert (tmp_path / "gaits" / "walk-1.25" / "joint_angles.png").is_file()
