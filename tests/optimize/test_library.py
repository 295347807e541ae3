"""Every shipped controller loads and fits its parameter space; bad files are refused."""

import json
import re

import pytest

from worker.optimize.library import (
    CONTROLLERS_DIR,
    ControllerError,
    list_controllers,
    load_controller,
    validate_controller,
)
from worker.sim import PRESETS, param_space


@pytest.mark.parametrize("path", list_controllers(), ids=lambda p: p.name)
def test_shipped_controller_loads_and_validates(path):
    controller = load_controller(path)
    config = validate_controller(controller)
    assert controller.name == path.stem
    for key in (
        "preset",
        "target_speed",
        "duration",
        "effort",
        "seed",
        "generations",
        "popsize",
        "wall_time_s",
        "command",
        "commit",
    ):
        assert key in controller.metadata, f"{path.name}: metadata.{key} missing"
    assert config.target_speed == controller.metadata["target_speed"]


@pytest.mark.parametrize("path", list_controllers(), ids=lambda p: p.name)
def test_shipped_controller_chain_is_in_the_repository(path):
    """Every command of a controller's chain wrote a file that ships beside it, each stage starts
    from the file the one before wrote, and the total wall time is the sum of the stages'."""
    meta = load_controller(path).metadata
    chain = meta.get("chain") or [meta["command"]]
    assert meta["command"] == " && ".join(chain)
    root = CONTROLLERS_DIR.parents[1]
    total, previous = 0.0, None
    for command in chain:
        out = re.search(r"--out (\S+)", command)
        assert out, f"{path.name}: a command without --out: {command}"
        start = re.search(r"--from (\S+)", command)
        assert (start.group(1) if start else None) == previous, f"{path.name}: {command}"
        stage = json.loads((root / out.group(1)).read_text())["metadata"]
        total += stage["wall_time_s"]
        previous = out.group(1)
    assert previous == path.relative_to(root).as_posix()
    assert meta.get("total_wall_time_s", meta["wall_time_s"]) == pytest.approx(total, abs=1.0)


def test_library_lists_json_files_only(tmp_path):
    (tmp_path / "b.json").write_text("{}")
    (tmp_path / "a.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("")
    assert [p.name for p in list_controllers(tmp_path)] == ["a.json", "b.json"]
    assert list_controllers(tmp_path / "none") == []
    assert CONTROLLERS_DIR.name == "controllers"


def controller_file(tmp_path, values=None, metadata=None, **extra):
    space = param_space(PRESETS["planar-walk-1.25"].config)
    data = {
        "name": "probe",
        "values": dict(space.initial) if values is None else values,
        "metadata": {"preset": "planar-walk-1.25"} if metadata is None else metadata,
        **extra,
    }
    path = tmp_path / "probe.json"
    path.write_text(json.dumps(data))
    return path, space


def test_a_complete_controller_validates(tmp_path):
    path, _ = controller_file(tmp_path)
    config = validate_controller(load_controller(path))
    assert config.planar and config.gait == "walk"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda v: v.pop("G_SOL"), "G_SOL: missing"),
        (lambda v: v.update(warp_drive=1.0), "warp_drive"),
        (lambda v: v.update(G_SOL=99.0), "G_SOL"),
    ],
)
def test_values_that_do_not_fit_are_refused(tmp_path, change, message):
    space = param_space(PRESETS["planar-walk-1.25"].config)
    values = dict(space.initial)
    change(values)
    path, _ = controller_file(tmp_path, values=values)
    with pytest.raises(ControllerError, match=message):
        validate_controller(load_controller(path))


def test_malformed_files_are_refused(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(ControllerError, match="JSON"):
        load_controller(path)
    path.write_text(json.dumps({"name": "x", "values": {"G_SOL": 1.0}}))
    with pytest.raises(ControllerError, match="metadata"):
        load_controller(path)
    path.write_text(json.dumps({"name": "x", "values": {"G_SOL": "1"}, "metadata": {}}))
    with pytest.raises(ControllerError, match="values.G_SOL"):
        load_controller(path)
    good, _ = controller_file(tmp_path, metadata={"preset": "moonwalk-9"})
    with pytest.raises(ControllerError, match="moonwalk-9"):
        validate_controller(load_controller(good))
    with pytest.raises(ControllerError, match="no such controller"):
        load_controller(tmp_path / "absent.json")
