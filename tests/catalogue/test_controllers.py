"""The one reader of controller files: the API's library, the worker's library, `load_params`
and warm starts all refuse the same malformed files, for the same reason, and read the same
values from a good one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.catalogue.library import Library
from catalogue import ControllerError, load_controller
from catalogue.controllers import CONTROLLERS_DIR, load_parameter_values
from worker.optimize import library as worker_library
from worker.optimize.warmstart import WarmStartError, load_parameter_set
from worker.sim import ParamError, load_params

GOOD = {"name": "probe", "values": {"G_SOL": 1.5, "p_SOL": 1}, "metadata": {"preset": "walk-1.0"}}

MALFORMED = [
    ({**GOOD, "values": {"G_SOL": "1.5"}}, "values.G_SOL must be a number"),
    ({**GOOD, "values": {"G_SOL": True}}, "values.G_SOL must be a number"),
    ({**GOOD, "values": {}}, "'values' must be a non-empty object"),
    ({**GOOD, "values": [1.0]}, "'values' must be a non-empty object"),
]


def write(tmp_path: Path, data: object, text: str | None = None) -> Path:
    path = tmp_path / "probe.json"
    path.write_text(text if text is not None else json.dumps(data))
    return path


def test_every_reader_reads_the_same_values(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD)
    expected = {"G_SOL": 1.5, "p_SOL": 1.0}
    assert load_controller(path).values == expected
    assert worker_library.load_controller(path).values == expected
    assert load_params(path) == expected
    assert load_parameter_set(str(path)).values == expected
    library_controller = Library(tmp_path).get("probe")
    assert library_controller is not None and library_controller.values == expected
    # the worker's controller is the catalogue's, with its SimConfig added
    config = worker_library.load_controller(path).config()
    assert (config.gait, config.target_speed, config.planar) == ("walk", 1.0, False)


@pytest.mark.parametrize(("data", "reason"), MALFORMED)
def test_every_reader_refuses_a_malformed_file_for_the_same_reason(
    tmp_path: Path, data: object, reason: str
) -> None:
    path = write(tmp_path, data)
    for read, error in (
        (load_controller, ControllerError),
        (worker_library.load_controller, ControllerError),
        (load_params, ParamError),
        (lambda p: load_parameter_set(str(p)), WarmStartError),
    ):
        with pytest.raises(error) as caught:
            read(path)
        assert reason in str(caught.value), (read, caught.value)
    assert Library(tmp_path).controllers() == {}  # left out of the API's list


def test_not_finite_and_not_json(tmp_path: Path) -> None:
    path = write(tmp_path, None, '{"values": {"G_SOL": NaN}, "metadata": {"preset": "walk-1.0"}}')
    with pytest.raises(ControllerError, match="values.G_SOL is not finite"):
        load_controller(path)
    with pytest.raises(ParamError, match="values.G_SOL is not finite"):
        load_params(path)
    path = write(tmp_path, None, "{not json")
    for read in (load_controller, load_parameter_values):
        with pytest.raises(ControllerError, match="not readable JSON"):
            read(path)
    with pytest.raises(ControllerError, match="no such controller file"):
        load_controller(tmp_path / "absent.json")


def test_a_library_file_needs_its_configuration_a_parameter_set_does_not(tmp_path: Path) -> None:
    path = write(tmp_path, {"values": {"G_SOL": 1.5}})
    with pytest.raises(ControllerError, match="missing 'metadata'"):
        load_controller(path)
    assert load_params(path) == {"G_SOL": 1.5}  # a parameter set: a controller file or flat
    path = write(tmp_path, {"G_SOL": 1.5})
    assert load_params(path) == {"G_SOL": 1.5}
    path = write(tmp_path, {**GOOD, "metadata": {"preset": "moonwalk-9"}})
    with pytest.raises(ControllerError, match="moonwalk-9"):
        load_controller(path).config_dict()


def test_the_api_serves_plain_names_only(tmp_path: Path) -> None:
    write(tmp_path, {**GOOD, "name": "a name/with a slash"})
    assert load_controller(tmp_path / "probe.json").name == "a name/with a slash"
    assert Library(tmp_path).controllers() == {}


def test_the_shipped_library_is_read_alike() -> None:
    names = {load_controller(p).name for p in sorted(CONTROLLERS_DIR.glob("*.json"))}
    assert names and names == set(Library(CONTROLLERS_DIR).controllers())
