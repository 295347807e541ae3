"""gaitlab optimize: bad input is one line on stderr; a run writes resumable files."""

import json
from pathlib import Path

import pytest

from worker.optimize.cli import BEST_FILE, CHECKPOINT_FILE, HISTORY_FILE, optimize_main
from worker.optimize.library import load_controller, validate_controller
from worker.optimize.report import report_main

SHORT = [
    "--preset",
    "planar-walk-1.25",
    "--duration",
    "0.5",
    "--popsize",
    "4",
    "--workers",
    "1",
    "--quiet",
    "--seed",
    "3",
]


@pytest.mark.parametrize(
    "argv",
    [
        ["--preset", "moonwalk-9", "--out", "{out}"],
        ["--generations", "0", "--out", "{out}"],
        ["--popsize", "many", "--out", "{out}"],
        ["--effort", "joy", "--out", "{out}"],
        ["--sigma", "-1", "--out", "{out}"],
        ["--duration", "nan", "--out", "{out}"],
        ["--duration", "1000", "--out", "{out}"],
        ["--target-speed", "0", "--out", "{out}"],
        ["--no-such-flag"],
        ["--preset", "walk-1.25"],
        ["--resume", "{out}/nothing-here"],
        ["--from", "{out}/absent.json", "--out", "{out}"],
        ["--resume", "{out}", "--seed", "4"],
        ["--model", "9", "--out", "{out}"],
        ["--resume", "{out}", "--model", "2"],
    ],
)
def test_bad_input_is_one_line_and_non_zero(argv, tmp_path, capsys):
    status = optimize_main([a.replace("{out}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("gaitlab optimize: error: ")
    assert err.count("\n") == 1


def test_a_run_writes_its_files_and_resumes_exactly(tmp_path, capsys):
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert optimize_main([*SHORT, "--generations", "3", "--out", str(straight)]) == 0
    assert optimize_main([*SHORT, "--generations", "2", "--out", str(split)]) == 0
    assert "best cost" in capsys.readouterr().out
    for name in (CHECKPOINT_FILE, HISTORY_FILE, BEST_FILE):
        assert (split / name).is_file()
    assert len(json.loads((split / HISTORY_FILE).read_text())) == 2
    assert optimize_main([*SHORT, "--out", str(split)]) == 2  # refuses to overwrite a run
    assert (
        optimize_main(["--resume", str(split), "--generations", "3", "--workers", "1", "--quiet"])
        == 0
    )

    history_a = json.loads((straight / HISTORY_FILE).read_text())
    history_b = json.loads((split / HISTORY_FILE).read_text())
    for key in ("best_cost", "median_cost", "worst_cost", "sigma"):
        assert [h[key] for h in history_a] == [h[key] for h in history_b]

    best = load_controller(split / BEST_FILE)
    validate_controller(best)
    straight_best = json.loads((straight / BEST_FILE).read_text())
    assert best.values == straight_best["values"]
    meta = best.metadata
    assert meta["generations"] == 3 and meta["popsize"] == 4 and meta["seed"] == 3
    assert meta["planar"] is True and meta["preset"] == "planar-walk-1.25"
    assert meta["command"].startswith("gaitlab optimize --preset planar-walk-1.25 --generations 3")
    assert meta["commit"]


def test_warm_start_from_a_run_into_3d(tmp_path):
    planar = tmp_path / "planar"
    assert optimize_main([*SHORT, "--generations", "1", "--out", str(planar)]) == 0
    run3d = tmp_path / "3d"
    argv = [
        "--preset",
        "walk-1.25",
        "--from",
        str(planar),
        "--duration",
        "0.3",
        "--generations",
        "1",
        "--popsize",
        "4",
        "--workers",
        "1",
        "--quiet",
        "--objective",
        "bootstrap",
        "--out",
        str(run3d),
    ]
    assert optimize_main(argv) == 0
    planar_best = json.loads((planar / BEST_FILE).read_text())["values"]
    doc = json.loads((run3d / BEST_FILE).read_text())
    assert doc["metadata"]["from"] == str(planar)
    assert doc["metadata"]["planar"] is False
    assert doc["metadata"]["objective"] == "bootstrap"
    planar_meta = json.loads((planar / BEST_FILE).read_text())["metadata"]
    assert doc["metadata"]["from_command"] == planar_meta["command"]
    assert doc["metadata"]["total_wall_time_s"] >= planar_meta["wall_time_s"]
    assert "--objective bootstrap" in doc["metadata"]["command"]
    assert set(planar_best) < set(doc["values"])


LIBRARY = Path(__file__).resolve().parents[2] / "data" / "controllers"


def test_a_controller_is_re_tuned_on_its_own_model_revision_unless_told(tmp_path):
    source = LIBRARY / "walk-1.25-rev6-robust-cp.json"
    argv = ["--preset", "walk-1.25", "--from", str(source), "--duration", "0.2"]
    argv += ["--generations", "1", "--popsize", "4", "--workers", "1", "--quiet"]
    own, told = tmp_path / "own", tmp_path / "told"
    assert optimize_main([*argv, "--out", str(own)]) == 0
    assert optimize_main([*argv, "--model", "4", "--out", str(told)]) == 0
    own_doc = json.loads((own / BEST_FILE).read_text())
    told_doc = json.loads((told / BEST_FILE).read_text())
    assert own_doc["metadata"]["config"]["model"] == 6
    assert "--model 6" in own_doc["metadata"]["command"]
    # revision 5's knee gains are searched on 6 and not on 4 (catalogue/parameters.py)
    assert "K_sp_knee" in own_doc["values"] and "K_sp_knee" not in told_doc["values"]
    assert told_doc["metadata"]["config"]["model"] == 4
    # the preset alone stays on the preset's revision
    plain = tmp_path / "plain"
    assert optimize_main([*SHORT, "--generations", "1", "--out", str(plain)]) == 0
    assert json.loads((plain / BEST_FILE).read_text())["metadata"]["config"]["model"] == 1


def test_report_bad_input(tmp_path, capsys):
    assert report_main([str(tmp_path / "absent.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gaitlab report: error: ") and err.count("\n") == 1
