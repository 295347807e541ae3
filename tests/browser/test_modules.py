"""The dashboard's modules, run in the browser on real inputs: the shipped band file, the API's
error bodies, a run's compiled model and recording."""

from __future__ import annotations

import pytest

from tests.browser.live import ROOT, LiveApp

pytestmark = pytest.mark.browser

BANDS_CSV = (ROOT / "data" / "reference" / "walking_normative_bands.csv").read_text()


def test_a_band_file_is_read_like_the_shipped_bands(admin_page) -> None:  # type: ignore[no-untyped-def]
    result = admin_page.evaluate(
        """async (csv) => {
          const m = await import('/static/js/bands.js');
          const { request } = await import('/static/js/api.js');
          const fromFile = m.bandsFromCsv(csv, 'walking_normative_bands.csv');
          const fromApi = m.bandsFromApi(await request('/reference/bands'));
          const errors = [];
          for (const bad of ['gait_cycle_percent,a_min\\n0,1', 'x,y\\n1,2\\n3,4', 'gait_cycle_percent,knee_min,knee_mean,knee_max\\n0,1,2,3\\n1,2,oops,4']) {
            try { m.bandsFromCsv(bad); errors.push(null); } catch (e) { errors.push(e.message); }
          }
          return { vars: Object.keys(fromFile.vars).sort(), apiVars: Object.keys(fromApi.vars).sort(),
                   same: JSON.stringify(fromFile.vars.knee_flexion_deg) === JSON.stringify(fromApi.vars.knee_flexion_deg),
                   n: fromFile.percent.length, source: fromApi.source, errors };
        }""",
        BANDS_CSV,
    )
    assert (
        result["vars"]
        == result["apiVars"]
        == sorted(
            [
                "pelvis_tilt_deg",
                "pelvis_list_deg",
                "pelvis_rotation_deg",
                "hip_flexion_deg",
                "knee_flexion_deg",
                "ankle_dorsiflexion_deg",
                "grf_vertical_bw",
            ]
        )
    )
    assert result["same"] and result["n"] == 101
    assert "Bovi et al. 2011" in result["source"]
    assert all(result["errors"]), result["errors"]
    assert "oops" in result["errors"][2]


def test_the_api_error_body_maps_to_fields(admin_page, stack: LiveApp) -> None:  # type: ignore[no-untyped-def]
    with stack.client() as c:
        res = c.post(
            "/api/runs",
            json={
                "preset": "walk-1.25",
                "popsize": 1,
                "warm_start": {"run_id": 0},
                "effort": "joy",
            },
        )
    assert res.status_code == 422
    fields = admin_page.evaluate(
        """async (body) => {
          const { fieldErrors, messageFor } = await import('/static/js/api.js');
          const f = fieldErrors(body);
          return { popsize: messageFor(f, 'popsize'), warm: messageFor(f, 'warm_start'),
                   effort: messageFor(f, 'effort'), seed: messageFor(f, 'seed') };
        }""",
        res.json(),
    )
    assert "greater than or equal to 2" in fields["popsize"]
    assert "greater than or equal to 1" in fields["warm"]
    assert fields["effort"]
    assert fields["seed"] is None


def test_the_replay_reads_the_body_tree_of_the_run_model(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    run_id = finished_run["id"]
    with stack.client() as c:
        model = c.get(f"/api/runs/{run_id}/model")
        rec = c.get(f"/api/runs/{run_id}/recordings/latest").json()
    assert model.status_code == 200, model.text
    names = rec["trajectories"]["bodies"]["names"]
    parsed = admin_page.evaluate(
        """async ({xml, names, pose}) => {
          const m = await import('/static/js/replay.js');
          const model = m.parseModel(xml);
          return { parents: model.parents, shapeBodies: [...new Set(model.shapes.map((s) => s.body))],
                   inferred: m.inferParents(names, pose) };
        }""",
        {"xml": model.text, "names": names, "pose": rec["trajectories"]["bodies"]["pos"][0]},
    )
    assert sorted(parsed["parents"]) == sorted(names)
    roots = [n for n, p in parsed["parents"].items() if p is None]
    assert roots == [names[0]]
    assert set(parsed["shapeBodies"]) <= set(names) and len(parsed["shapeBodies"]) >= len(names) - 2
    # Without a model, the tree guessed from the names is the model's tree.
    assert parsed["inferred"] == parsed["parents"]


def test_rotation_and_hull(admin_page) -> None:  # type: ignore[no-untyped-def]
    out = admin_page.evaluate(
        """async () => {
          const m = await import('/static/js/replay.js');
          const s = Math.SQRT1_2;
          return { z90: m.rotate([s, 0, 0, s], [1, 0, 0]), y90: m.rotate([s, 0, s, 0], [0, 0, 1]),
                   hull: m.hull([[0, 0], [2, 0], [1, 1], [2, 2], [0, 2], [1, 0.5]]) };
        }"""
    )
    assert out["z90"] == pytest.approx([0, 1, 0], abs=1e-12)
    assert out["y90"] == pytest.approx([1, 0, 0], abs=1e-12)
    assert sorted(map(tuple, out["hull"])) == [(0, 0), (0, 2), (2, 0), (2, 2)]


def test_the_vendored_three_modules_load_without_a_bundler(admin_page) -> None:  # type: ignore[no-untyped-def]
    """three.js's two build files and its OrbitControls addon, whose bare `from 'three'` is
    rewritten to the file beside it: one instance of three, no import map needed."""
    out = admin_page.evaluate(
        """async () => {
          const THREE = await import('/static/vendor/three/three.module.js');
          const core = await import('/static/vendor/three/three.core.js');
          const { OrbitControls } = await import('/static/vendor/three/OrbitControls.js');
          const { loadThree } = await import('/static/js/replay3d.js');
          const loaded = await loadThree();
          const camera = new THREE.PerspectiveCamera();
          const controls = new OrbitControls(camera, document.createElement('div'));
          return { revision: THREE.REVISION, same: core.Vector3 === THREE.Vector3,
                   sameLoaded: loaded.THREE === THREE && loaded.OrbitControls === OrbitControls,
                   isControls: controls instanceof THREE.Controls };
        }"""
    )
    assert out == {"revision": "187", "same": True, "sameLoaded": True, "isControls": True}


def test_the_3d_replay_reads_every_geom_of_the_run_model(
    admin_page, stack: LiveApp, finished_run: dict
) -> None:  # type: ignore[no-untyped-def]
    import xml.etree.ElementTree as ET

    with stack.client() as c:
        mjcf = c.get(f"/api/runs/{finished_run['id']}/model").text
    expected = []
    for body in [None, *ET.fromstring(mjcf).iter("body")]:
        parent = ET.fromstring(mjcf).find("worldbody") if body is None else body
        for g in parent.findall("geom"):
            expected.append(
                [body.get("name") if body is not None else None, g.get("type", "sphere")]
            )
    parsed = admin_page.evaluate(
        """async (xml) => {
          const m = await import('/static/js/replay3d.js');
          const geoms = m.parseGeoms(xml);
          const fromto = m.parseGeoms('<mujoco><worldbody><body name="b"><geom type="capsule" size="0.1" fromto="0 0 0 0 0 2"/></body></worldbody></mujoco>')[0];
          return { geoms: geoms.map((g) => [g.body, g.type]), fromto,
                   colors: [m.activationColor(0), m.activationColor(1), m.activationColor(2)], scale: m.GRF_SCALE_M };
        }""",
        mjcf,
    )
    assert sorted(map(tuple, parsed["geoms"]), key=str) == sorted(map(tuple, expected), key=str)
    assert parsed["fromto"]["pos"] == [0, 0, 1] and parsed["fromto"]["size"] == [0.1, 1]
    assert parsed["fromto"]["quat"] == pytest.approx([1, 0, 0, 0])
    rest, full, beyond = parsed["colors"]
    assert full == beyond and full[0] > 0.7 > full[2] and rest[2] > rest[0]
    assert parsed["scale"] == 0.4
