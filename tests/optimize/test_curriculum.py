"""The staged optimization that makes the gait library: its output carries its whole recipe."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from worker.optimize import curriculum
from worker.sim import load_params

STAGE = ["--preset", "planar-walk-1.25", "--popsize", "4", "--workers", "1"]


def run(tmp: Path, name: str, *extra: str) -> dict:
    out = tmp / f"{name}.json"
    code = curriculum.main([*STAGE, "--stages", "bootstrap:0.3:2:0.3", *extra, "--out", str(out)])
    assert code == 0
    return json.loads(out.read_text())


def test_a_stage_started_from_another_carries_its_chain(tmp_path: Path) -> None:
    first = run(tmp_path, "first")
    second = run(tmp_path, "second", "--from", str(tmp_path / "first.json"))
    m1, m2 = first["metadata"], second["metadata"]
    assert m1["chain"] == [m1["command"]]
    assert len(m2["chain"]) == 2 and m2["chain"][0] == m1["command"]
    assert m2["command"] == " && ".join(m2["chain"])
    assert m2["generations"] == 4
    assert m1["total_wall_time_s"] == pytest.approx(m1["wall_time_s"], abs=0.1)
    assert m2["total_wall_time_s"] == pytest.approx(m1["wall_time_s"] + m2["wall_time_s"], abs=0.2)
    # the written values load as a parameter set
    assert load_params(tmp_path / "second.json")


def test_a_bad_stage_list_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    code = curriculum.main([*STAGE, "--stages", "paper:10:5", "--out", str(tmp_path / "x.json")])
    assert code == 2
    err = capsys.readouterr().err
    assert "--stages" in err and err.count("\n") == 1
