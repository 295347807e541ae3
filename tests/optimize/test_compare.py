"""Gaits side by side: each replayed on its own body, overlaid on the human bands."""

import json

from worker.optimize import compare
from worker.optimize.library import controller_path


def _weak_copy(tmp_path):
    doc = json.loads(controller_path("planar-walk-1.25").read_text())
    doc["name"] = "planar-walk-1.25-weak-soleus"
    doc["metadata"]["strength"] = {"SOL": 0.8}
    path = tmp_path / "weak.json"
    path.write_text(json.dumps(doc))
    return path


def test_two_controllers_side_by_side_each_on_its_body(tmp_path, capsys):
    weak = _weak_copy(tmp_path)
    out = tmp_path / "figures"
    source = str(controller_path("planar-walk-1.25"))
    assert compare.main([source, str(weak), "--duration", "4", "--out", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == ["planar-walk-1.25", "planar-walk-1.25-weak-soleus"]
    assert rows[0]["body"] == "1.75 m, 72 kg" and rows[1]["body"] == "1.75 m, 72 kg, SOL 80 %"
    # the weaker soleus changes the replay: the same values, another gait
    assert rows[0]["cost_of_transport"] != rows[1]["cost_of_transport"]
    assert 0.0 < rows[0]["plantarflexor_metabolic_share"] < 1.0
    assert (out / "gait_cycle.png").stat().st_size > 10_000
    assert (out / "joint_moments.png").stat().st_size > 10_000
    table = compare.markdown_table(rows)
    assert table.splitlines()[0] == "| | planar-walk-1.25 | planar-walk-1.25-weak-soleus |"
    assert "| body | 1.75 m, 72 kg | 1.75 m, 72 kg, SOL 80 % |" in table


def test_bad_input_is_one_line(tmp_path, capsys):
    source = str(controller_path("planar-walk-1.25"))
    for argv in (
        [source],
        [source, str(tmp_path / "absent.json")],
        [source, source, "--duration", "0"],
    ):
        assert compare.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("compare: error: ") and err.count("\n") == 1, err
