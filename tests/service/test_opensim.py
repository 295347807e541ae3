"""GET /api/runs/{id}/export.mot|sto: a recorded best gait as OpenSim Storage files, read back
here (header fields, nColumns and nRows as written, time increasing, every value the
recording's under the documented names and signs); readable through share links like the
recording; 404 for a run the credential may not read or without a recording, 422 for another
format; and `gaitlab export`."""

from __future__ import annotations

import gzip
import json
from typing import Any

import pytest

from backend.client import Client
from backend.models import Recording
from backend.runs import pipeline
from catalogue import opensim

from .conftest import SMALL_RUN
from .factories import grow_history

SQLITE = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)


@pytest.fixture(scope="module")
def recorded() -> dict[str, Any]:
    """A real recording: 0.3 s of the 3D walk-1.25-rev2, 31 samples at 100 Hz."""
    library = pytest.importorskip("worker.optimize.library")
    from worker.optimize.evaluate import json_safe
    from worker.sim import simulate

    controller = library.load_controller("walk-1.25-rev2")
    result = simulate(controller.values, controller.config(duration=0.3, record=True))
    return json.loads(json.dumps(json_safe(result.to_dict()), allow_nan=False))


def run_with_recording(client, users, db, document, headers=None) -> tuple[int, int]:  # type: ignore[no-untyped-def]
    response = client.post(
        "/api/runs", json={**SMALL_RUN, "preset": "walk-1.25"}, headers=headers or users.ana
    )
    rid = response.json()["id"]
    grow_history(db, rid, 3)
    with db.write() as session:
        pipeline.store_recording(session, rid, 1, 2.0, {"cost": 2.0}, kept=3)
        pipeline.store_recording(session, rid, 2, 1.0, document, kept=3)
    return rid, 2


@SQLITE
def test_the_motion_is_the_recording_s_joint_angles(client, users, db, recorded) -> None:  # type: ignore[no-untyped-def]
    rid, generation = run_with_recording(client, users, db, recorded)
    response = client.get(f"/api/runs/{rid}/export.mot", headers=users.ana)
    assert response.status_code == 200, response.text
    assert (
        f'filename="run-{rid}-generation-{generation}.mot"'
        in response.headers["content-disposition"]
    )
    header, columns = opensim.read_storage(response.text)
    assert header["name"] == f"run-{rid}-generation-{generation}"
    assert header["version"] == "1" and header["inDegrees"] == "yes"
    traj = recorded["trajectories"]
    joints = traj["joint_angles_deg"]
    assert int(header["nRows"]) == len(traj["time"]) == 31
    assert int(header["nColumns"]) == len(columns)
    assert all(len(v) == int(header["nRows"]) for v in columns.values())
    names = list(columns)
    assert names[:7] == [
        "time",
        "pelvis_tilt",
        "pelvis_list",
        "pelvis_rotation",
        "pelvis_tx",
        "pelvis_ty",
        "pelvis_tz",
    ]
    expected = {"hip_flexion_r", "hip_adduction_l", "knee_angle_r", "ankle_angle_l", "mtp_angle_r"}
    expected |= {"subtalar_angle_r", "lumbar_extension", "lumbar_bending", "arm_flex_r"}
    assert expected <= set(names) and len(names) == 1 + 3 + 3 + 14 + 3 + 8
    time = columns["time"]
    assert all(b > a for a, b in zip(time, time[1:], strict=False)) and time == traj["time"]
    assert columns["pelvis_tilt"] == joints["pelvis_tilt"]
    assert columns["hip_flexion_r"] == joints["hip_flexion_r"]
    assert columns["hip_adduction_l"] == joints["hip_adduction_l"]
    assert columns["ankle_angle_r"] == joints["ankle_dorsiflexion_r"]
    assert columns["mtp_angle_l"] == joints["toe_extension_l"]
    # gait2392's knee_angle is negative in flexion; the lumbar joint's extension is positive
    assert columns["knee_angle_r"] == [-v for v in joints["knee_flexion_r"]]
    assert max(joints["knee_flexion_r"]) > 1.0 and max(columns["knee_angle_r"]) < 0.0
    assert columns["lumbar_extension"] == [-v for v in joints["back_flexion"]]
    assert columns["arm_add_r"] == [-v for v in joints["shoulder_abduction_r"]]
    # the pelvis's origin in OpenSim's ground frame: x forward, y up, z to the right
    bodies = traj["bodies"]
    pelvis = bodies["names"].index("pelvis")
    assert columns["pelvis_tx"] == [frame[pelvis][0] for frame in bodies["pos"]]
    assert columns["pelvis_ty"] == [frame[pelvis][2] for frame in bodies["pos"]]
    assert columns["pelvis_tz"] == [-frame[pelvis][1] for frame in bodies["pos"]]
    assert 0.8 < columns["pelvis_ty"][0] < 1.2  # standing height of a 1.75 m body's pelvis


@SQLITE
def test_the_states_are_the_recording_s_activations(client, users, db, recorded) -> None:  # type: ignore[no-untyped-def]
    rid, _ = run_with_recording(client, users, db, recorded)
    response = client.get(f"/api/runs/{rid}/export.sto", headers=users.ana)
    assert response.status_code == 200, response.text
    header, columns = opensim.read_storage(response.text)
    assert header["inDegrees"] == "no" and header["version"] == "1"
    muscles = recorded["trajectories"]["muscles"]
    assert list(columns) == ["time", *(f"/forceset/{m}/activation" for m in muscles["names"])]
    assert int(header["nColumns"]) == 17 and int(header["nRows"]) == 31
    for name in muscles["names"]:
        assert columns[f"/forceset/{name}/activation"] == muscles["activation"][name]
    assert 0.0 < max(columns["/forceset/SOL_r/activation"]) <= 1.0


@SQLITE
def test_a_chosen_recording_and_runs_without_one(client, users, db, recorded) -> None:  # type: ignore[no-untyped-def]
    rid, _ = run_with_recording(client, users, db, recorded)
    # generation 1's recording holds no trajectories; generation 0 has none at all
    response = client.get(f"/api/runs/{rid}/export.mot?generation=1", headers=users.ana)
    assert response.status_code == 404
    assert "no trajectories" in response.json()["detail"]
    assert (
        client.get(f"/api/runs/{rid}/export.mot?generation=0", headers=users.ana).status_code == 404
    )
    ok = client.get(f"/api/runs/{rid}/export.mot?generation=2", headers=users.ana)
    assert ok.status_code == 200
    bare = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    response = client.get(f"/api/runs/{bare}/export.sto", headers=users.ana)
    assert response.status_code == 404 and response.json()["detail"] == "recording not found"


@SQLITE
def test_who_reads_the_export(client, users, db, recorded) -> None:  # type: ignore[no-untyped-def]
    rid, _ = run_with_recording(client, users, db, recorded)
    other, _ = run_with_recording(client, users, db, recorded)
    assert client.get(f"/api/runs/{rid}/export.mot", headers=users.ben).status_code == 404
    assert client.get(f"/api/runs/{rid}/export.mot", headers=users.admin).status_code == 200
    assert client.get(f"/api/runs/{rid}/export.mot").status_code == 401
    share = users.bearer(client.post(f"/api/runs/{rid}/shares", headers=users.ana).json()["token"])
    for fmt in ("mot", "sto"):
        assert client.get(f"/api/runs/{rid}/export.{fmt}", headers=share).status_code == 200
        assert client.get(f"/api/runs/{other}/export.{fmt}", headers=share).status_code == 404
    # the share link reads nothing but its run: not the chart of runs against speed
    assert client.get(f"/api/speeds?runs={rid}", headers=share).status_code == 403


@SQLITE
@pytest.mark.parametrize("tail", ["export.csv", "export.MOT", "export.mot?generation=x"])
def test_a_bad_format_or_generation_is_a_422_naming_it(client, users, db, tail) -> None:  # type: ignore[no-untyped-def]
    rid = client.post("/api/runs", json=SMALL_RUN, headers=users.ana).json()["id"]
    response = client.get(f"/api/runs/{rid}/{tail}", headers=users.ana)
    assert response.status_code == 422, response.text
    field = "generation" if "generation" in tail else "format"
    assert [e["field"] for e in response.json()["errors"]] == [field]


def test_the_client_and_the_command_line(
    client, users, db, recorded, tmp_path, capsys, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    import backend.cli.remote as remote
    from backend.cli import main

    rid, _ = run_with_recording(client, users, db, recorded)
    api = Client("http://testserver", users.ana_token, http=client)
    text = api.opensim(rid, "mot")
    assert text == client.get(f"/api/runs/{rid}/export.mot", headers=users.ana).text
    assert opensim.read_storage(api.opensim(rid, "sto", generation=2))[0]["nColumns"] == "17"

    out = tmp_path / "gait.mot"
    monkeypatch.setattr(
        remote,
        "api_client",
        lambda _args: Client("http://testserver", users.ana_token, http=client),
    )
    assert main(["export", str(rid), "--format", "mot", "--out", str(out)]) == 0
    assert out.read_text() == text
    # a bad argument: one line on stderr and a non-zero exit status, nothing written
    capsys.readouterr()
    assert main(["export", str(rid), "--format", "csv", "--out", str(tmp_path / "x")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--format" in err and not (tmp_path / "x").exists()
    assert main(["export", "zero", "--format", "mot", "--out", str(tmp_path / "x")]) != 0
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    # an unreadable run: the API's 404, in one line
    theirs, _ = run_with_recording(client, users, db, recorded, headers=users.ben)
    assert main(["export", str(theirs), "--format", "sto", "--out", str(tmp_path / "y")]) == 1
    assert "404" in capsys.readouterr().err and not (tmp_path / "y").exists()


@SQLITE
def test_the_stored_recording_is_what_is_exported(db, client, users, recorded) -> None:  # type: ignore[no-untyped-def]
    """The export reads the stored (gzip-compressed) document, not a copy of it."""
    rid, generation = run_with_recording(client, users, db, recorded)
    with db.read() as session:
        row = session.query(Recording).filter_by(run_id=rid, generation=generation).one()
        stored = json.loads(gzip.decompress(row.data))
    assert (
        opensim.export(stored, "mot", f"run-{rid}-generation-{generation}")
        == client.get(f"/api/runs/{rid}/export.mot", headers=users.ana).text
    )


def test_a_controller_file_exported_offline(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """`gaitlab export FILE.json`: the controller replayed here, over --duration."""
    pytest.importorskip("worker.optimize.library")
    from backend.cli import main
    from catalogue.controllers import CONTROLLERS_DIR

    out = tmp_path / "planar.mot"
    argv = ["export", str(CONTROLLERS_DIR / "planar-walk-1.25.json"), "--format", "mot"]
    assert main([*argv, "--out", str(out), "--duration", "0.2"]) == 0
    header, columns = opensim.read_storage(out.read_text())
    assert header["name"] == "planar-walk-1.25" and int(header["nRows"]) == 21
    assert int(header["nColumns"]) == len(columns)
    # planar: the sagittal coordinates only, and the pelvis's translations
    assert "hip_adduction_r" not in columns and "knee_angle_l" in columns
    assert "pelvis_tx" in columns and columns["pelvis_tx"][-1] > columns["pelvis_tx"][0]
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "x"), "--duration", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--duration" in err and not (tmp_path / "x").exists()
    missing = ["export", str(tmp_path / "nothing.json"), "--format", "sto", "--out", "y"]
    assert main(missing) == 2
    assert capsys.readouterr().err.count("\n") == 1
