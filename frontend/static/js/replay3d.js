// 3D replay of a recorded gait, drawn with three.js (vendored under ../vendor/three/, loaded
// only when a 3D view is first shown) from the run's own MJCF: one mesh per geom (capsules,
// cylinders, boxes, spheres, ellipsoids and the ground plane) at its local pose in its body,
// each body posed per frame from the recording's positions and quaternions (MuJoCo's w, x, y, z;
// z up, which the scene keeps: the camera's up is +z). Ground reaction forces are arrows at
// each foot, GRF_SCALE_M metres per body weight; each muscle is a thin tube between schematic
// anchors on the bones it spans, coloured by its activation (activationColor). A second gait
// may be overlaid, ghosted (translucent), its pelvis moved over the ground onto the first's.
// The recording's world (./world.js): the whole scene is turned by the slope (gravity down,
// uphill rising ahead), the uneven ground is a mesh of the recorded heights in the floor's
// place, and each push is an arrow at the pushed body while it acts. The ground drawn is the
// first gait's; a ghost's pushes are drawn ghosted at its own bodies.
import { h, saveBlob } from './dom.js';
import { PUSH_COLOR, geomQuat, rotate, stopPlayback } from './replay.js';
import { PUSH_LEGEND_N, PUSH_MAX_M, PUSH_SCALE_M_PER_N, activePushes, describeWorld, groundAt, heightAt, pushArrow, readWorld, slopeAt } from './world.js';

const THREE_URL = '../vendor/three/three.module.js';
const ORBIT_URL = '../vendor/three/OrbitControls.js';

/** Metres of arrow per body weight of ground reaction force (the 2D replay's scale too). */
export const GRF_SCALE_M = 0.4;
/** Radius of a muscle's tube (m). */
const MUSCLE_RADIUS_M = 0.011;
const SIDE_COLOR = { l: 0x1b9e77, r: 0xd95f02, c: 0x5a6478 };

let threeLoaded = null;
/** three.js and its OrbitControls, imported once. */
export function loadThree() {
  if (!threeLoaded) {
    threeLoaded = Promise.all([import(THREE_URL), import(ORBIT_URL)])
      .then(([THREE, orbit]) => ({ THREE, OrbitControls: orbit.OrbitControls }))
      .catch((err) => { threeLoaded = null; throw err; });
  }
  return threeLoaded;
}

const nums = (text) => (text ? text.trim().split(/\s+/).map(Number) : null);

/**
 * Every geom of an MJCF document (text), in document order, with the attributes MuJoCo's own
 * defaults would leave: {body (null for the world's), name, type, size, pos, quat ([w,x,y,z]),
 * rgba, group}. `fromto` capsules and cylinders become a pos, a quat and a half-length. Geom
 * classes of <default> are followed for type, size, rgba and group.
 */
export function parseGeoms(xmlText) {
  const doc = new DOMParser().parseFromString(xmlText, 'application/xml');
  if (doc.getElementsByTagName('parsererror').length) throw new Error('The model is not valid XML.');
  const defaults = {};
  const ATTRS = ['type', 'size', 'rgba', 'group'];
  const readDefault = (el, inherited) => {
    const cls = el.getAttribute('class') || 'main';
    const geom = [...el.children].find((c) => c.tagName === 'geom');
    const own = { ...inherited };
    if (geom) for (const a of ATTRS) if (geom.hasAttribute(a)) own[a] = geom.getAttribute(a);
    defaults[cls] = own;
    for (const child of el.children) if (child.tagName === 'default') readDefault(child, own);
  };
  for (const d of doc.getElementsByTagName('default')) {
    if (d.parentElement && d.parentElement.tagName === 'mujoco') readDefault(d, {});
  }
  const world = doc.getElementsByTagName('worldbody')[0];
  if (!world) throw new Error('The model has no worldbody.');
  const geoms = [];
  const walk = (el, bodyName, childclass) => {
    for (const child of el.children) {
      if (child.tagName === 'geom') geoms.push(readGeom(child, bodyName, childclass, defaults));
      else if (child.tagName === 'body') walk(child, child.getAttribute('name'), child.getAttribute('childclass') || childclass);
    }
  };
  walk(world, null, null);
  return geoms;
}

function readGeom(g, body, childclass, defaults) {
  const cls = g.getAttribute('class') || childclass || 'main';
  const def = defaults[cls] || defaults.main || {};
  const attr = (k) => (g.hasAttribute(k) ? g.getAttribute(k) : def[k] ?? null);
  const type = attr('type') || 'sphere';
  const size = nums(attr('size')) || [0.005];
  let pos = nums(g.getAttribute('pos')) || [0, 0, 0];
  let quat = geomQuat(g);
  const fromto = nums(g.getAttribute('fromto'));
  if (fromto && fromto.length === 6) {
    const a = fromto.slice(0, 3);
    const d = [fromto[3] - a[0], fromto[4] - a[1], fromto[5] - a[2]];
    const len = Math.hypot(...d) || 1e-9;
    pos = [a[0] + d[0] / 2, a[1] + d[1] / 2, a[2] + d[2] / 2];
    quat = quatFromZ(d.map((v) => v / len));
    size[1] = len / 2;
  }
  return {
    body, name: g.getAttribute('name') || '', type, size, pos, quat,
    rgba: nums(attr('rgba')) || [0.5, 0.5, 0.5, 1], group: Number(attr('group') || 0),
  };
}

/** The rotation [w,x,y,z] taking +z to the unit vector z. */
function quatFromZ(z) {
  const c = z[2];
  if (c < -0.999999) return [0, 1, 0, 0];
  const s = Math.sqrt((1 + c) * 2);
  return [s / 2, -z[1] / s, z[0] / s, 0];
}

/** Activation (0–1) to a colour: slate at rest, through amber, to red when fully active. */
export function activationColor(a) {
  const stops = [[0, [0.72, 0.77, 0.84]], [0.5, [0.96, 0.64, 0.2]], [1, [0.75, 0.1, 0.1]]];
  const x = Math.max(0, Math.min(1, Number(a) || 0));
  const k = x <= 0.5 ? 0 : 1;
  const [x0, c0] = stops[k];
  const [x1, c1] = stops[k + 1];
  const f = (x - x0) / (x1 - x0);
  return c0.map((v, i) => v + f * (c1[i] - v));
}

/**
 * Schematic lines of action of the eight muscles of each leg, between bones (not the model's
 * moment-arm geometry): each end is a point a fraction of the way from a body to the next body
 * of its chain (the joint), offset in the first body's frame (m; x forward, y the leg's
 * outward side, z up when standing).
 */
const NEXT = { pelvis: 'thigh', thigh: 'shank', shank: 'foot', foot: 'toes' };
const MUSCLE_PATHS = {
  HFL: [['pelvis', 1, [0.05, 0, 0.06]], ['thigh', 0.15, [0.035, 0, 0]]],
  GLU: [['pelvis', 1, [-0.08, 0, 0.05]], ['thigh', 0.25, [-0.045, 0, 0]]],
  HAM: [['pelvis', 1, [-0.05, 0, -0.03]], ['shank', 0.1, [-0.035, 0, 0]]],
  RF: [['pelvis', 1, [0.06, 0, 0.02]], ['shank', 0.03, [0.05, 0, 0]]],
  VAS: [['thigh', 0.35, [0.05, 0.02, 0]], ['shank', 0.05, [0.045, 0.02, 0]]],
  GAS: [['thigh', 0.92, [-0.04, 0, 0]], ['foot', 0, [-0.05, 0, -0.02]]],
  SOL: [['shank', 0.3, [-0.03, 0.015, 0]], ['foot', 0, [-0.05, 0.015, -0.02]]],
  TA: [['shank', 0.25, [0.035, 0, 0]], ['foot', 0.6, [0, 0, 0.012]]],
};

/** World position of a muscle anchor at frame i, or null when a body is missing. */
function anchorAt(frames, i, side, [segment, fraction, offset]) {
  const own = segment === 'pelvis' ? 'pelvis' : `${segment}_${side}`;
  const next = `${NEXT[segment]}_${side}`;
  const a = frames.index[own];
  const b = frames.index[next];
  if (a === undefined) return null;
  const pa = frames.pos[i][a];
  const pb = b === undefined ? pa : frames.pos[i][b];
  const outward = side === 'l' ? 1 : -1;
  const r = rotate(frames.quat[i][a], [offset[0], offset[1] * outward, offset[2]]);
  return [0, 1, 2].map((c) => pa[c] + fraction * (pb[c] - pa[c]) + r[c]);
}

function sideOf(name) {
  const m = String(name || '').match(/_([lr])$/);
  return m ? m[1] : 'c';
}

// ---- the player ------------------------------------------------------------------------------

export class Replay3D {
  /**
   * root: where the player goes. Options: `controls` (false: no own play/slider/speed, a
   * SyncReplays-like driver sets times with setTimes), `label` (the canvas's text alternative),
   * `idPrefix` (ids of the controls, unique on the page).
   */
  constructor(root, { controls = true, label = '3D view of the best gait', idPrefix = 'replay3d' } = {}) {
    this.root = root;
    this.label = label;
    this.actors = [];
    this.t = 0;
    this.speed = 1;
    this.playing = false;
    this.raf = null;
    this.ready = null;
    this.three = null;
    this.recorder = null;
    this.canvas = h('canvas', {
      class: 'replay-canvas replay3d-canvas', id: `${idPrefix}-canvas`, role: 'img', tabindex: '0',
      aria: { label },
      dataset: { meshes: '0', ghostMeshes: '0', muscles: '0', frame: '0', pushes: '0', pushesActive: '0', terrainCells: '0', slopeDeg: '0' },
    });
    this.caption = h('figcaption', { id: `${idPrefix}-caption`, text: 'Drag to orbit, scroll to zoom, right-drag to pan; on the focused view the arrow keys pan and Shift + arrow keys orbit, space plays or pauses, comma and period step a frame.' });
    this.canvas.setAttribute('aria-describedby', `${idPrefix}-caption`);
    this.note = h('p', { class: 'muted small replay-note', id: `${idPrefix}-note` });
    this.legend = h('p', { class: 'small replay3d-legend' },
      h('span', { text: 'Muscle activation 0 ' }),
      h('span', { class: 'activation-ramp', aria: { hidden: 'true' } }),
      h('span', { text: ' 1 · ' }),
      h('span', { text: `GRF arrows: ${GRF_SCALE_M * 100} cm per body weight (left green, right orange)` }),
      this.pushLegend = h('span', { class: 'replay3d-push-legend', hidden: true,
        text: ` · push arrows (purple): ${Math.round(PUSH_LEGEND_N * PUSH_SCALE_M_PER_N * 100)} cm per ${PUSH_LEGEND_N} N, at most ${PUSH_MAX_M} m` }));
    const figure = h('figure', { class: 'replay-view replay3d-view' }, this.canvas, this.caption);
    root.append(figure, this.legend);
    if (controls) this.buildControls(idPrefix);
    root.append(this.note);
    this.resizeObserver = new ResizeObserver(() => this.render());
    this.resizeObserver.observe(this.canvas);
  }

  buildControls(idPrefix) {
    this.playBtn = h('button', { type: 'button', class: 'btn', id: `${idPrefix}-play`, aria: { pressed: 'false' }, text: 'Play' });
    this.scrub = h('input', { type: 'range', min: '0', max: '0', step: '1', value: '0', id: `${idPrefix}-scrub`, aria: { label: 'Replay time (3D)' } });
    this.timeOut = h('output', { class: 'replay-time', for: `${idPrefix}-scrub`, text: '0.00 s' });
    this.speedSel = h('select', { id: `${idPrefix}-speed` },
      [['0.25', '¼×'], ['0.5', '½×'], ['1', '1× (real time)'], ['2', '2×']].map(([v, t]) => h('option', { value: v, text: t, selected: v === '1' })));
    this.resetBtn = h('button', { type: 'button', class: 'btn', id: `${idPrefix}-reset`, text: 'Reset view' });
    this.videoBtn = h('button', { type: 'button', class: 'btn', id: `${idPrefix}-video`, aria: { pressed: 'false' }, text: 'Record video' });
    if (typeof MediaRecorder === 'undefined' || !this.canvas.captureStream) this.videoBtn.disabled = true;
    this.root.append(h('div', { class: 'replay-controls' },
      this.playBtn,
      h('label', { class: 'visually-hidden', for: `${idPrefix}-scrub`, text: 'Replay time (3D)' }),
      this.scrub, this.timeOut,
      h('label', { for: `${idPrefix}-speed`, class: 'small', text: 'Speed ' }), this.speedSel,
      this.resetBtn, this.videoBtn));
    this.playBtn.addEventListener('click', () => this.toggle());
    this.scrub.addEventListener('input', () => {
      this.pause();
      const main = this.actors[0];
      if (!main) return;
      const k = Math.min(Number(this.scrub.value), main.frames.time.length - 1);
      this.t = main.frames.time[k] - main.frames.time[0];
      this.draw();
    });
    this.speedSel.addEventListener('change', () => { this.speed = Number(this.speedSel.value); });
    this.resetBtn.addEventListener('click', () => this.resetView());
    this.videoBtn.addEventListener('click', () => (this.recorder ? this.stopVideo() : this.startVideo()));
    this.root.addEventListener('keydown', (ev) => {
      const tag = ev.target.tagName;
      if (ev.target === this.scrub || tag === 'SELECT' || tag === 'BUTTON') return;
      if (ev.key === ' ' || ev.key === 'k') { ev.preventDefault(); this.toggle(); }
      else if (ev.key === ',' || ev.key === '.') { ev.preventDefault(); this.step(ev.key === '.' ? 1 : -1); }
    });
  }

  /** Sets up three.js once: renderer, camera, orbit controls, lights, grid. */
  async init() {
    if (!this.ready) {
      this.ready = (async () => {
        const { THREE, OrbitControls } = await loadThree();
        this.three = THREE;
        let renderer;
        try {
          renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
        } catch {
          throw new Error('WebGL is not available in this browser; the 2D replay shows the same gait.');
        }
        renderer.setPixelRatio(window.devicePixelRatio || 1);
        renderer.setClearColor(0xf7f9fc, 1);
        this.renderer = renderer;
        const scene = new THREE.Scene();
        this.scene = scene;
        const camera = new THREE.PerspectiveCamera(40, 2, 0.05, 200);
        camera.up.set(0, 0, 1); // MuJoCo's z up
        this.camera = camera;
        scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 2.2));
        const sun = new THREE.DirectionalLight(0xffffff, 1.6);
        sun.position.set(2, -3, 5);
        scene.add(sun, sun.target);
        this.sun = sun;
        // the simulated world (level floor, z up), turned by the slope of the first gait's
        this.tilted = new THREE.Group();
        scene.add(this.tilted);
        const grid = groundGrid(THREE, 10, 0.5);
        this.tilted.add(grid);
        this.grid = grid;
        this.controls = new OrbitControls(camera, this.canvas);
        this.controls.listenToKeyEvents(this.canvas);
        this.controls.addEventListener('change', () => this.render());
        this.resetView();
      })();
    }
    return this.ready;
  }

  resetView() {
    if (!this.camera) return;
    const p = this.shownGround(this.rootPosition(this.actors[0]) || [0, 0, 0.9]);
    this.controls.target.set(p[0], p[1], p[2] + 0.85);
    this.camera.position.set(p[0] + 1.1, p[1] - 3.1, p[2] + 1.3);
    this.followFrom = p;
    this.controls.update();
    this.render();
  }

  /** With a slope ahead, the scene is the bent ground's tangent plane under the first gait's
   * pelvis (simulated point `sim`): turned by the slope there and moved so that the ground's
   * point under the pelvis is where the bent ground has it (world.js, groundAt). */
  followSlope(world, sim) {
    if (!this.tilted || !world || world.slopeFrom === null || !world.slopeDeg) return;
    const THREE = this.three;
    const [fx, fy] = [Math.cos(world.heading), Math.sin(world.heading)];
    const s = sim[0] * fx + sim[1] * fy;
    const th = slopeAt(world, s);
    const [g, h] = groundAt(world, s);
    this.tilted.quaternion.setFromAxisAngle(new THREE.Vector3(-fy, fx, 0), -th);
    const da = g - s * Math.cos(th);
    this.tilted.position.set(da * fx, da * fy, h - s * Math.sin(th));
    this.tilted.updateMatrixWorld();
    this.canvas.dataset.slopeHereDeg = ((th * 180) / Math.PI).toFixed(2);
  }

  /** Where the floor's point under the simulated point p is shown (the slope turns it). */
  shownGround(p) {
    if (!this.tilted) return [p[0], p[1], 0];
    this.tilted.updateMatrixWorld();
    const v = this.tilted.localToWorld(new this.three.Vector3(p[0], p[1], 0));
    return [v.x, v.y, v.z];
  }

  /**
   * items: [{trajectories, modelXml, label, world}], the first drawn solid, the others ghosted;
   * `world`, the recording's (none: the flat floor, no pushes).
   * Resolves when the scene is built; rejects (with a message for the page) without WebGL or
   * without the model.
   */
  async load(items) {
    await this.init();
    const THREE = this.three;
    for (const actor of this.actors) this.tilted.remove(actor.group);
    this.actors = [];
    if (this.terrainMesh) { this.tilted.remove(this.terrainMesh); this.terrainMesh.geometry.dispose(); this.terrainMesh = null; }
    const keep = this.t;
    items.forEach((item, k) => {
      const bodies = item.trajectories && item.trajectories.bodies;
      if (!bodies || !Array.isArray(bodies.pos) || !bodies.pos.length || !Array.isArray(bodies.quat)) return;
      if (!item.modelXml) return;
      const frames = {
        names: bodies.names, pos: bodies.pos, quat: bodies.quat,
        index: Object.fromEntries(bodies.names.map((n, i) => [n, i])),
        time: item.trajectories.time || bodies.pos.map((_, i) => i * 0.01),
        grf: item.trajectories.grf_bw || null,
        activation: (item.trajectories.muscles || {}).activation || null,
      };
      const world = readWorld(item.world);
      this.actors.push(this.buildActor(THREE, frames, parseGeoms(item.modelXml), k > 0, item.label, world));
    });
    for (const actor of this.actors) this.tilted.add(actor.group);
    const main = this.actors[0];
    const world = main ? main.world : readWorld(null);
    this.setGround(THREE, world, main);
    this.pushLegend.hidden = !this.actors.some((a) => a.world.pushes.length);
    Object.assign(this.canvas.dataset, {
      pushes: String(world.pushes.length),
      terrainCells: String(world.terrain ? world.terrain.rows * world.terrain.cols : 0),
      slopeDeg: String(world.slopeDeg),
    });
    this.canvas.dataset.meshes = String(main ? main.meshes : 0);
    this.canvas.dataset.ghostMeshes = String(this.actors.slice(1).reduce((s, a) => s + a.meshes, 0));
    this.canvas.dataset.muscles = String(main ? main.muscles.length : 0);
    if (!main) {
      this.note.textContent = 'The 3D replay needs a recording with body poses and the run\'s model.';
      this.render();
      return;
    }
    const n = main.frames.time.length;
    if (this.scrub) this.scrub.max = String(n - 1);
    this.t = Math.min(keep, this.duration());
    const ghosts = this.actors.slice(1).map((a) => a.label).filter(Boolean);
    const described = describeWorld(world);
    this.note.textContent = `${main.meshes} geoms of the run's model, ${n} poses; ${main.muscles.length} muscles coloured by activation`
      + (ghosts.length ? `; ghosted, its pelvis moved over the ground onto the first's: ${ghosts.join(', ')}` : '')
      + (described ? `; the world: ${described}` : '')
      + (ghosts.length && (world.terrain || world.slopeDeg) ? ' (the ground drawn is the first gait\'s).' : '.');
    this.canvas.setAttribute('aria-label', `${this.label}: the model's ${main.meshes} geoms posed from the recording, with ground reaction force arrows and muscles coloured by activation${ghosts.length ? `, ${ghosts.join(', ')} ghosted beside it` : ''}${described ? `; ${described}` : ''}.`);
    this.resetView();
    this.draw();
  }

  buildActor(THREE, frames, geoms, ghost, label, world) {
    const group = new THREE.Group();
    const material = (rgba, side) => {
      const color = new THREE.Color(rgba[0], rgba[1], rgba[2]);
      if (side !== 'c') color.lerp(new THREE.Color(SIDE_COLOR[side]), 0.35);
      return new THREE.MeshLambertMaterial({
        color, transparent: ghost || rgba[3] < 1, opacity: ghost ? 0.3 : rgba[3], depthWrite: !ghost,
      });
    };
    const bodies = {};
    let meshes = 0;
    for (const g of geoms) {
      const geometry = geomGeometry(THREE, g);
      if (!geometry) continue;
      if (g.body === null && ghost) continue; // one ground for all
      const mesh = new THREE.Mesh(geometry, material(g.rgba, sideOf(g.body)));
      mesh.position.set(...g.pos);
      mesh.quaternion.set(g.quat[1], g.quat[2], g.quat[3], g.quat[0]);
      mesh.userData.geom = g.name;
      if (g.body === null) {
        if (g.type === 'plane') {
          Object.assign(mesh.material, { polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 }); // under the grid
          mesh.userData.plane = true;
        }
        group.add(mesh);
      } else {
        if (frames.index[g.body] === undefined) continue; // a body the recording lacks
        if (!bodies[g.body]) { bodies[g.body] = new THREE.Group(); group.add(bodies[g.body]); }
        bodies[g.body].add(mesh);
      }
      meshes += 1;
    }
    const muscles = [];
    const unit = new THREE.CylinderGeometry(MUSCLE_RADIUS_M, MUSCLE_RADIUS_M, 1, 8, 1, false);
    unit.rotateX(Math.PI / 2); // along z
    for (const side of ['l', 'r']) {
      for (const [muscle, path] of Object.entries(MUSCLE_PATHS)) {
        const name = `${muscle}_${side}`;
        const series = frames.activation && frames.activation[name];
        if (!series) continue;
        const mat = new THREE.MeshLambertMaterial({ color: 0xb8c4d6, transparent: ghost, opacity: ghost ? 0.35 : 1 });
        const mesh = new THREE.Mesh(unit, mat);
        mesh.userData.muscle = name;
        group.add(mesh);
        muscles.push({ name, side, path, series, mesh });
      }
    }
    const arrows = {};
    for (const s of ['left', 'right']) {
      const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 1, SIDE_COLOR[s[0]], 0.08, 0.05);
      if (ghost) arrow.traverse((o) => { if (o.material) { o.material.transparent = true; o.material.opacity = 0.35; } });
      arrow.visible = false;
      group.add(arrow);
      arrows[s] = arrow;
    }
    const pushes = world.pushes.map((push) => {
      const arrow = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, new THREE.Color(...PUSH_COLOR.map((c) => c / 255)), 0.1, 0.06);
      arrow.traverse((o) => { if (o.material) { o.material.transparent = ghost; o.material.opacity = ghost ? 0.35 : 1; o.material.depthTest = false; } });
      arrow.renderOrder = 2; // over the body it points at
      arrow.visible = false;
      arrow.userData.push = push.body;
      group.add(arrow);
      return { push, arrow };
    });
    return { group, bodies, frames, muscles, arrows, pushes, meshes, ghost, label, world, t: 0 };
  }

  /** The first gait's ground: the scene turned by its slope, its uneven ground a mesh of the
   * recorded heights in the floor's place (the plane and the grid hidden), else the floor. */
  setGround(THREE, world, main) {
    const lateral = new THREE.Vector3(-Math.sin(world.heading), Math.cos(world.heading), 0);
    this.tilted.quaternion.setFromAxisAngle(lateral, (-world.slopeDeg * Math.PI) / 180);
    this.tilted.position.set(0, 0, 0);
    this.tilted.updateMatrixWorld();
    if (main) this.followSlope(world, this.rootPosition(main, 0)); // a slope ahead: level first
    const t = world.terrain;
    this.grid.visible = !t;
    if (main) main.group.traverse((o) => { if (o.userData.plane) o.visible = !t; });
    if (!t) return;
    const geo = new THREE.BufferGeometry();
    const positions = new Float32Array(t.rows * t.cols * 3);
    const colors = new Float32Array(t.rows * t.cols * 3);
    const [c, s] = [Math.cos(t.heading), Math.sin(t.heading)];
    const span = Math.max(1e-6, 2.5 * (t.roughness || 0.01));
    const low = new THREE.Color(0x8d98a8);
    const high = new THREE.Color(0xe6e9ee);
    const mix = new THREE.Color();
    for (let i = 0; i < t.rows; i += 1) {
      for (let j = 0; j < t.cols; j += 1) {
        const k = 3 * (i * t.cols + j);
        const x = t.x0 + j * t.cell;
        const y = t.y0 + i * t.cell;
        const z = Number(t.heights[i][j]) || 0;
        positions[k] = x * c - y * s;
        positions[k + 1] = x * s + y * c;
        positions[k + 2] = z;
        mix.copy(low).lerp(high, Math.max(0, Math.min(1, 0.5 + z / (2 * span))));
        colors[k] = mix.r; colors[k + 1] = mix.g; colors[k + 2] = mix.b;
      }
    }
    const index = [];
    for (let i = 0; i + 1 < t.rows; i += 1) {
      for (let j = 0; j + 1 < t.cols; j += 1) {
        const a = i * t.cols + j;
        index.push(a, a + 1, a + t.cols + 1, a, a + t.cols + 1, a + t.cols);
      }
    }
    geo.setAttribute('position', new THREE.BufferAttribute(positions, 3));
    geo.setAttribute('color', new THREE.BufferAttribute(colors, 3));
    geo.setIndex(index);
    geo.computeVertexNormals();
    const mesh = new THREE.Mesh(geo, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide }));
    mesh.userData.terrain = true;
    this.terrainMesh = mesh;
    this.tilted.add(mesh);
  }

  duration() {
    const main = this.actors[0];
    if (!main) return 0;
    const { time } = main.frames;
    return time[time.length - 1] - time[0];
  }

  rootPosition(actor, i = null) {
    if (!actor) return null;
    const k = i ?? frameAt(actor.frames.time, actor.t ?? 0);
    const b = actor.frames.index.pelvis ?? 0;
    return actor.frames.pos[k][b];
  }

  /** Times (s since each recording's start) of every actor, for a driver such as SyncReplays. */
  setTimes(times) {
    this.actors.forEach((a, k) => { a.t = times[k] ?? times[0] ?? 0; });
    this.t = this.actors[0] ? this.actors[0].t : 0;
    this.pose();
  }

  /** Poses every actor at this.t (the ghosts at the same time unless setTimes gave theirs). */
  draw() {
    this.actors.forEach((a) => { a.t = this.t; });
    this.pose();
  }

  pose() {
    if (!this.three) return;
    const THREE = this.three;
    const main = this.actors[0];
    for (const actor of this.actors) {
      const { frames } = actor;
      const i = frameAt(frames.time, actor.t);
      actor.frame = i;
      for (const [name, group] of Object.entries(actor.bodies)) {
        const b = frames.index[name];
        const p = frames.pos[i][b];
        const q = frames.quat[i][b];
        group.position.set(p[0], p[1], p[2]);
        group.quaternion.set(q[1], q[2], q[3], q[0]);
      }
      for (const m of actor.muscles) {
        const a = anchorAt(frames, i, m.side, m.path[0]);
        const b = anchorAt(frames, i, m.side, m.path[1]);
        if (!a || !b) { m.mesh.visible = false; continue; }
        const d = new THREE.Vector3(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
        const len = d.length();
        m.mesh.visible = len > 1e-6;
        m.mesh.position.set((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2);
        m.mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), d.normalize());
        m.mesh.scale.set(1, 1, len);
        const [r, g, bl] = activationColor(m.series[Math.min(i, m.series.length - 1)]);
        m.mesh.material.color.setRGB(r, g, bl);
      }
      this.poseArrows(THREE, actor, i);
      this.posePushes(THREE, actor, i);
    }
    // each ghost is moved over the ground so that its pelvis is where the first gait's is
    if (main) {
      const p = this.rootPosition(main, main.frame);
      for (const ghost of this.actors.slice(1)) {
        const q = this.rootPosition(ghost, ghost.frame);
        ghost.group.position.set(p[0] - q[0], p[1] - q[1], 0);
      }
    }
    if (main) {
      // the camera follows the pelvis over the ground (up or down a slope), keeping the angle
      // the user orbited to
      const sim = this.rootPosition(main, main.frame);
      this.followSlope(main.world, sim);
      const p = this.shownGround(sim);
      if (this.followFrom) {
        const dx = p[0] - this.followFrom[0];
        const dy = p[1] - this.followFrom[1];
        const dz = p[2] - this.followFrom[2];
        this.camera.position.x += dx; this.camera.position.y += dy; this.camera.position.z += dz;
        this.controls.target.x += dx; this.controls.target.y += dy; this.controls.target.z += dz;
        this.controls.update();
      }
      this.followFrom = p;
      this.sun.position.set(p[0] + 2, p[1] - 3, p[2] + 5);
      this.sun.target.position.set(p[0], p[1], p[2]);
      this.grid.position.set(Math.round(sim[0]), Math.round(sim[1]), 0.002);
      this.canvas.dataset.frame = String(main.frame);
      this.canvas.dataset.pushesActive = String(main.pushes.filter((x) => x.arrow.visible).length);
      if (this.scrub) {
        this.scrub.value = String(main.frame);
        this.timeOut.textContent = `${(main.frames.time[main.frame] - main.frames.time[0]).toFixed(2)} s`;
      }
    }
    this.render();
  }

  /** An arrow at each foot in contact: vertical GRF up, horizontal GRF along the heading
   * (the pelvis' forward axis over the ground, the frame the recording's horizontal is in). */
  poseArrows(THREE, actor, i) {
    const { frames } = actor;
    const pelvis = frames.index.pelvis ?? 0;
    const fwd = rotate(frames.quat[i][pelvis], [1, 0, 0]);
    const n = Math.hypot(fwd[0], fwd[1]) || 1;
    const heading = [fwd[0] / n, fwd[1] / n];
    for (const s of ['left', 'right']) {
      const arrow = actor.arrows[s];
      const grf = frames.grf;
      const v = grf && grf[`${s}_vertical`] ? grf[`${s}_vertical`][i] : 0;
      const foot = frames.index[`foot_${s[0]}`];
      if (!v || v <= 0.01 || foot === undefined) { arrow.visible = false; continue; }
      const hz = (grf[`${s}_horizontal`] && grf[`${s}_horizontal`][i]) || 0;
      const vec = new THREE.Vector3(hz * heading[0], hz * heading[1], v).multiplyScalar(GRF_SCALE_M);
      const len = vec.length();
      const p = frames.pos[i][foot];
      arrow.position.set(p[0], p[1], heightAt(actor.world, p[0], p[1]));
      arrow.setDirection(vec.normalize());
      arrow.setLength(len, Math.min(0.08, len * 0.4), Math.min(0.05, len * 0.25));
      arrow.visible = true;
    }
  }

  /** An arrow at each pushed body while its push acts (since the previous frame), its head at
   * the body's centre of mass. */
  posePushes(THREE, actor, i) {
    if (!actor.pushes.length) return;
    const { frames } = actor;
    const acting = new Set(activePushes(actor.world, i > 0 ? frames.time[i - 1] : frames.time[0], frames.time[i]));
    for (const { push, arrow } of actor.pushes) {
      const b = frames.index[push.body];
      if (!acting.has(push) || b === undefined || !(push.newtons > 0)) { arrow.visible = false; continue; }
      const { tail, length } = pushArrow(push, frames.pos[i][b], frames.quat[i][b], rotate);
      arrow.position.set(...tail);
      arrow.setDirection(new THREE.Vector3(...push.force).normalize());
      arrow.setLength(length, Math.min(0.1, length * 0.4), Math.min(0.06, length * 0.25));
      arrow.visible = true;
    }
  }

  render() {
    if (!this.renderer) return;
    const w = this.canvas.clientWidth || 300;
    const hgt = this.canvas.clientHeight || 240;
    const size = this.renderer.getSize(new this.three.Vector2());
    if (size.x !== w || size.y !== hgt) {
      this.renderer.setSize(w, hgt, false);
      this.camera.aspect = w / hgt;
      this.camera.updateProjectionMatrix();
    }
    this.renderer.render(this.scene, this.camera);
  }

  step(frames) {
    const main = this.actors[0];
    if (!main) return;
    this.pause();
    const { time } = main.frames;
    const k = Math.max(0, Math.min(time.length - 1, frameAt(time, this.t) + frames));
    this.t = time[k] - time[0];
    this.draw();
  }

  toggle() { if (this.playing) this.pause(); else this.play(); }

  play() {
    if (!this.actors.length || this.playing) return;
    if (this.t >= this.duration()) this.t = 0;
    this.playing = true;
    if (this.playBtn) { this.playBtn.textContent = 'Pause'; this.playBtn.setAttribute('aria-pressed', 'true'); }
    let last = null;
    const tick = (now) => {
      if (!this.playing) return;
      if (last !== null) this.t += ((now - last) / 1000) * this.speed;
      last = now;
      if (this.t >= this.duration()) {
        if (this.recorder) { this.t = this.duration(); this.draw(); this.stopVideo(); return; }
        this.t = 0; // loop
      }
      this.draw();
      this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }

  pause() {
    stopPlayback(this);
  }

  /** Records the canvas (MediaRecorder on its captureStream) from the start to the end of the
   * recording at the chosen speed, or until stopped, and saves it as a .webm file. */
  startVideo() {
    if (!this.actors.length || this.recorder || !this.renderer) return;
    const type = ['video/webm;codecs=vp9', 'video/webm;codecs=vp8', 'video/webm']
      .find((t) => MediaRecorder.isTypeSupported(t));
    if (!type) { this.note.textContent = 'This browser cannot record WebM video.'; return; }
    const stream = this.canvas.captureStream(30);
    const chunks = [];
    const recorder = new MediaRecorder(stream, { mimeType: type });
    recorder.addEventListener('dataavailable', (ev) => { if (ev.data && ev.data.size) chunks.push(ev.data); });
    recorder.addEventListener('stop', () => {
      for (const track of stream.getTracks()) track.stop();
      saveBlob(new Blob(chunks, { type: 'video/webm' }), `${this.filename || 'gait'}-3d.webm`);
      this.note.textContent = 'The video is saved (WebM).';
    });
    this.recorder = recorder;
    this.videoBtn.textContent = 'Stop recording';
    this.videoBtn.setAttribute('aria-pressed', 'true');
    this.pause();
    this.t = 0;
    this.draw();
    recorder.start(250);
    this.play();
  }

  stopVideo() {
    const recorder = this.recorder;
    if (!recorder) return;
    this.recorder = null;
    this.pause();
    this.videoBtn.textContent = 'Record video';
    this.videoBtn.setAttribute('aria-pressed', 'false');
    // the last frame drawn goes into the stream before it ends
    requestAnimationFrame(() => { this.render(); recorder.stop(); });
  }

  destroy() {
    this.pause();
    if (this.recorder) { const r = this.recorder; this.recorder = null; r.stop(); }
    this.resizeObserver.disconnect();
    if (this.controls) this.controls.dispose();
    if (this.renderer) this.renderer.dispose();
  }
}

/** A geom's three.js geometry, in the geom's own frame (MuJoCo's: capsules and cylinders along
 * z, sizes as half-lengths), or null for a type not drawn (meshes, height fields). */
function geomGeometry(THREE, g) {
  const [s0, s1, s2] = g.size;
  switch (g.type) {
    case 'plane': {
      const w = s0 > 0 ? 2 * s0 : 40;
      const d = s1 > 0 ? 2 * s1 : 40;
      return new THREE.PlaneGeometry(w, d);
    }
    case 'capsule': {
      const geo = new THREE.CapsuleGeometry(s0, 2 * (s1 || 0), 6, 16);
      geo.rotateX(Math.PI / 2);
      return geo;
    }
    case 'cylinder': {
      const geo = new THREE.CylinderGeometry(s0, s0, 2 * (s1 || 0), 16);
      geo.rotateX(Math.PI / 2);
      return geo;
    }
    case 'box':
      return new THREE.BoxGeometry(2 * s0, 2 * (s1 ?? s0), 2 * (s2 ?? s0));
    case 'sphere':
      return new THREE.SphereGeometry(s0, 20, 14);
    case 'ellipsoid': {
      const geo = new THREE.SphereGeometry(1, 20, 14);
      geo.scale(s0, s1 ?? s0, s2 ?? s0);
      return geo;
    }
    default:
      return null;
  }
}

/** Lines every `step` metres over a square of ±`half` m on the ground (z = 0), the metre
 * lines darker; the grid is moved with the pelvis by whole squares. */
function groundGrid(THREE, half, step) {
  const minor = [];
  const major = [];
  for (let k = -half; k <= half + 1e-9; k += step) {
    const into = Math.abs(k - Math.round(k)) < 1e-9 ? major : minor;
    // in short pieces: a long line that passes behind the camera is clipped wrongly by some
    // software renderers
    for (let m = -half; m < half - 1e-9; m += step) into.push(k, m, 0, k, m + step, 0, m, k, 0, m + step, k, 0);
  }
  const group = new THREE.Group();
  for (const [points, color] of [[minor, 0xa9b2bf], [major, 0x6b7685]]) {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
    group.add(new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color })));
  }
  return group;
}

/** The last sample at or before t seconds after the first one. */
function frameAt(time, t) {
  const target = time[0] + t + 1e-9;
  let lo = 0;
  let hi = time.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (time[mid] <= target) lo = mid; else hi = mid - 1;
  }
  return lo;
}
