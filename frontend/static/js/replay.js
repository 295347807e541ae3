// Replay of the best gait from its recorded body poses (100 Hz positions and orientations of the
// 15 bodies), drawn on two canvases: a side view (x forward, z up, seen from the right) and a
// front view (y lateral, z up, seen from ahead). Segment shapes come from the run's MJCF model
// (capsules, spheres, boxes in each body's frame); without it, a skeleton joins each body to its
// parent. The recording's world (./world.js) adds the ground as it was (a slope, shown tilted
// with gravity down, and the uneven ground's profile under the pelvis) and an arrow at each
// pushed body while its push acts.
import { h } from './dom.js';
import {
  PUSH_LEGEND_N, PUSH_SCALE_M_PER_N, activePushes, describeWorld, heightAt, pushArrow, readWorld, tilt,
} from './world.js';

// ---- geometry --------------------------------------------------------------------------------

/** Rotates v by the unit quaternion q = [w, x, y, z] (MuJoCo's convention). */
export function rotate(q, v) {
  const [w, x, y, z] = q;
  const [vx, vy, vz] = v;
  // t = 2 * (q_vec × v); v' = v + w t + q_vec × t
  const tx = 2 * (y * vz - z * vy);
  const ty = 2 * (z * vx - x * vz);
  const tz = 2 * (x * vy - y * vx);
  return [
    vx + w * tx + (y * tz - z * ty),
    vy + w * ty + (z * tx - x * tz),
    vz + w * tz + (x * ty - y * tx),
  ];
}

const nums = (text) => (text ? text.trim().split(/\s+/).map(Number) : null);

/** Quaternion of a geom's frame from the MJCF attributes MuJoCo writes (quat, axisangle, zaxis). */
export function geomQuat(el) {
  const quat = nums(el.getAttribute('quat'));
  if (quat && quat.length === 4) {
    const n = Math.hypot(...quat) || 1;
    return quat.map((v) => v / n);
  }
  const zaxis = nums(el.getAttribute('zaxis'));
  if (zaxis && zaxis.length === 3) {
    const n = Math.hypot(...zaxis) || 1;
    const z = zaxis.map((v) => v / n);
    // Rotation taking [0,0,1] to z.
    const c = z[2];
    if (c < -0.999999) return [0, 1, 0, 0];
    const axis = [-z[1], z[0], 0];
    const s = Math.sqrt((1 + c) * 2);
    return [s / 2, axis[0] / s, axis[1] / s, 0];
  }
  const aa = nums(el.getAttribute('axisangle'));
  if (aa && aa.length === 4) {
    const n = Math.hypot(aa[0], aa[1], aa[2]) || 1;
    const half = aa[3] / 2;
    return [Math.cos(half), (aa[0] / n) * Math.sin(half), (aa[1] / n) * Math.sin(half), (aa[2] / n) * Math.sin(half)];
  }
  return [1, 0, 0, 0];
}

/**
 * Body tree and visual shapes from an MJCF document (text). Geom defaults from <default>
 * classes are followed for type and size. Returns {parents: {body: parent|null}, shapes: [...]}
 * where each shape is in its body's frame: {body, kind: 'capsule'|'sphere'|'box', ...}.
 */
export function parseModel(xmlText) {
  const doc = new DOMParser().parseFromString(xmlText, 'application/xml');
  if (doc.getElementsByTagName('parsererror').length) throw new Error('The model is not valid XML.');
  const defaults = {};
  const readDefaults = (el, inherited) => {
    for (const child of el.children) {
      if (child.tagName !== 'default') continue;
      const cls = child.getAttribute('class') || 'main';
      const geom = [...child.children].find((c) => c.tagName === 'geom');
      const own = { ...inherited };
      if (geom) for (const attr of ['type', 'size', 'fromto']) if (geom.hasAttribute(attr)) own[attr] = geom.getAttribute(attr);
      defaults[cls] = own;
      readDefaults(child, own);
    }
  };
  for (const d of doc.getElementsByTagName('default')) {
    if (d.parentElement && d.parentElement.tagName === 'mujoco') {
      const cls = d.getAttribute('class') || 'main';
      const geom = [...d.children].find((c) => c.tagName === 'geom');
      const own = {};
      if (geom) for (const attr of ['type', 'size', 'fromto']) if (geom.hasAttribute(attr)) own[attr] = geom.getAttribute(attr);
      defaults[cls] = own;
      readDefaults(d, own);
    }
  }
  const parents = {};
  const shapes = [];
  const world = doc.getElementsByTagName('worldbody')[0];
  if (!world) throw new Error('The model has no worldbody.');
  const walk = (el, parentName, childclass) => {
    for (const child of el.children) {
      if (child.tagName !== 'body') continue;
      const name = child.getAttribute('name');
      const cc = child.getAttribute('childclass') || childclass;
      if (name) parents[name] = parentName;
      for (const g of child.children) {
        if (g.tagName !== 'geom') continue;
        const cls = g.getAttribute('class') || cc || 'main';
        const def = defaults[cls] || defaults.main || {};
        const attr = (k) => (g.hasAttribute(k) ? g.getAttribute(k) : def[k] ?? null);
        const type = attr('type') || 'sphere';
        const size = nums(attr('size')) || [0.02];
        const fromto = nums(g.getAttribute('fromto'));
        const pos = nums(g.getAttribute('pos')) || [0, 0, 0];
        const q = geomQuat(g);
        const geomName = g.getAttribute('name') || '';
        if ((type === 'capsule' || type === 'cylinder') && fromto && fromto.length === 6) {
          shapes.push({ body: name, name: geomName, kind: 'capsule', a: fromto.slice(0, 3), b: fromto.slice(3), r: size[0] });
        } else if (type === 'capsule' || type === 'cylinder') {
          const half = size[1] || 0;
          shapes.push({ body: name, name: geomName, kind: 'capsule', a: addV(pos, rotate(q, [0, 0, -half])), b: addV(pos, rotate(q, [0, 0, half])), r: size[0] });
        } else if (type === 'sphere' || type === 'ellipsoid') {
          shapes.push({ body: name, name: geomName, kind: 'sphere', c: pos, r: size[0] });
        } else if (type === 'box') {
          const [sx, sy, sz] = [size[0], size[1] ?? size[0], size[2] ?? size[0]];
          const corners = [];
          for (const dx of [-sx, sx]) for (const dy of [-sy, sy]) for (const dz of [-sz, sz]) corners.push(addV(pos, rotate(q, [dx, dy, dz])));
          shapes.push({ body: name, name: geomName, kind: 'box', corners });
        }
      }
      walk(child, name, cc);
    }
  };
  walk(world, null, null);
  return { parents, shapes };
}

function addV(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }

/**
 * Parents by the model's naming when no MJCF is available: a body named NAME_l/NAME_r hangs off
 * the previous segment of its limb; otherwise each body joins the nearest earlier body.
 */
export function inferParents(names, firstPose) {
  const chains = [['pelvis', 'thigh', 'shank', 'foot', 'toes'], ['torso', 'upper_arm', 'forearm'], ['pelvis', 'torso', 'head']];
  const parents = {};
  names.forEach((name, i) => {
    const base = name.replace(/_[lr]$/, '');
    const side = name.match(/_([lr])$/);
    let parent;
    for (const chain of chains) {
      const k = chain.indexOf(base);
      if (k > 0) {
        const cand = side && k > 1 ? `${chain[k - 1]}_${side[1]}` : chain[k - 1];
        if (names.includes(cand)) { parent = cand; break; }
      }
    }
    if (parent === undefined && i > 0 && firstPose) {
      let best = null;
      let bestD = Infinity;
      for (let j = 0; j < i; j += 1) {
        const d = Math.hypot(...firstPose[i].map((v, c) => v - firstPose[j][c]));
        if (d < bestD) { bestD = d; best = names[j]; }
      }
      parent = best;
    }
    parents[name] = parent ?? null;
  });
  return parents;
}

// ---- the player ------------------------------------------------------------------------------

const SIDE_COLOR = { l: [27, 158, 119], r: [217, 95, 2], c: [90, 100, 120] };
/** The push arrows' colour (the 3D replay's too). */
export const PUSH_COLOR = [123, 50, 148];

/** Stops a player's animation frame loop and resets its play button (every replay's pause). */
export function stopPlayback(player) {
  player.playing = false;
  if (player.raf) cancelAnimationFrame(player.raf);
  player.raf = null;
  if (player.playBtn) {
    player.playBtn.textContent = 'Play';
    player.playBtn.setAttribute('aria-pressed', 'false');
  }
}

export class Replay {
  /** root: an element to build the player in. */
  constructor(root) {
    this.root = root;
    this.frames = null;
    this.model = null;
    this.world = readWorld(null);
    this.tilt = tilt(this.world);
    this.playing = false;
    this.t = 0; // seconds since the first sample
    this.speed = 1;
    this.raf = null;
    this.lastTick = null;

    this.side = h('canvas', { class: 'replay-canvas', role: 'img', aria: { label: 'Side view of the best gait' } });
    this.front = h('canvas', { class: 'replay-canvas', role: 'img', aria: { label: 'Front view of the best gait' } });
    this.playBtn = h('button', { type: 'button', class: 'btn', aria: { pressed: 'false' }, text: 'Play' });
    this.scrub = h('input', { type: 'range', min: '0', max: '0', step: '1', value: '0', id: 'replay-scrub', aria: { label: 'Replay time' } });
    this.speedSel = h('select', { id: 'replay-speed', aria: { label: 'Replay speed' } },
      [['0.25', '¼×'], ['0.5', '½×'], ['1', '1× (real time)'], ['2', '2×']].map(([v, t]) => h('option', { value: v, text: t, selected: v === '1' })));
    this.timeOut = h('output', { class: 'replay-time', for: 'replay-scrub', text: '0.00 s' });
    this.note = h('p', { class: 'muted small replay-note' });

    root.append(
      h('div', { class: 'replay-views' },
        h('figure', { class: 'replay-view' }, this.side, h('figcaption', { text: 'Side view (seen from the right)' })),
        h('figure', { class: 'replay-view narrow' }, this.front, h('figcaption', { text: 'Front view' }))),
      h('div', { class: 'replay-controls' },
        this.playBtn,
        h('label', { class: 'visually-hidden', for: 'replay-scrub', text: 'Replay time' }),
        this.scrub, this.timeOut,
        h('label', { for: 'replay-speed', class: 'small', text: 'Speed ' }), this.speedSel),
      this.note);

    this.playBtn.addEventListener('click', () => this.toggle());
    this.scrub.addEventListener('input', () => {
      this.pause();
      const { time } = this.frames || { time: [0] };
      const k = Math.min(Number(this.scrub.value), time.length - 1);
      this.t = time[k] - time[0];
      this.draw();
    });
    this.speedSel.addEventListener('change', () => { this.speed = Number(this.speedSel.value); });
    root.addEventListener('keydown', (ev) => {
      if (ev.target === this.scrub || ev.target.tagName === 'SELECT' || ev.target.tagName === 'BUTTON') return;
      if (ev.key === ' ' || ev.key === 'k') { ev.preventDefault(); this.toggle(); }
    });
    this.resizeObserver = new ResizeObserver(() => this.draw());
    this.resizeObserver.observe(this.side);
    this.resizeObserver.observe(this.front);
  }

  /** The sampling interval (s): the median step of the recorded times. */
  dt() {
    if (this.cachedDt) return this.cachedDt;
    const time = this.frames && this.frames.time;
    if (!time || time.length < 2) return 0.01;
    const steps = [];
    for (let k = 1; k < time.length; k += 1) steps.push(time[k] - time[k - 1]);
    steps.sort((a, b) => a - b);
    this.cachedDt = steps[Math.floor(steps.length / 2)] || 0.01;
    return this.cachedDt;
  }

  /** trajectories: Result.trajectories; modelXml: MJCF text or null; world: the recording's
   * world (null for a recording made before worlds were recorded: the flat floor). */
  load(trajectories, modelXml, world = null) {
    const bodies = trajectories && trajectories.bodies;
    this.world = readWorld(world);
    this.tilt = tilt(this.world);
    const t = this.world.terrain;
    Object.assign(this.root.dataset, {
      slopeDeg: String(this.world.slopeDeg),
      terrainCells: String(t ? t.rows * t.cols : 0),
      pushes: String(this.world.pushes.length),
      pushesActive: '0',
    });
    if (!bodies || !Array.isArray(bodies.pos) || !bodies.pos.length) {
      this.pause();
      this.frames = null;
      this.cachedDt = null;
      this.note.textContent = 'This recording has no body poses.';
      this.scrub.max = '0';
      this.draw();
      return;
    }
    const keepPosition = this.frames ? this.t / Math.max(this.duration(), 1e-9) : 0;
    this.cachedDt = null;
    this.frames = {
      names: bodies.names,
      pos: bodies.pos,
      quat: bodies.quat,
      time: trajectories.time || bodies.pos.map((_, i) => i * 0.01),
      grf: trajectories.grf_bw || null,
      contact: trajectories.contact || null,
    };
    let model = null;
    if (modelXml) {
      try { model = parseModel(modelXml); } catch { model = null; }
    }
    const parents = bodies.parents
      ? Object.fromEntries(bodies.names.map((n, i) => [n, bodies.parents[i] >= 0 ? bodies.names[bodies.parents[i]] : null]))
      : model && Object.keys(model.parents).length ? model.parents : inferParents(bodies.names, bodies.pos[0]);
    const shapes = model && Array.isArray(bodies.quat) ? model.shapes.filter((s) => bodies.names.includes(s.body)) : [];
    this.model = { parents, shapes, index: Object.fromEntries(bodies.names.map((n, i) => [n, i])) };
    const described = describeWorld(this.world);
    this.note.textContent = (shapes.length
      ? `${bodies.pos.length} poses at ${Math.round(1 / this.dt())} Hz; segment shapes from the run's model.`
      : `${bodies.pos.length} poses at ${Math.round(1 / this.dt())} Hz; skeleton joining each body to its parent.`)
      + (described ? ` The world: ${described}${this.world.pushes.length ? `; an arrow shows each push while it acts, ${Math.round(PUSH_LEGEND_N * PUSH_SCALE_M_PER_N * 100)} cm per ${PUSH_LEGEND_N} N` : ''}.` : '');
    for (const canvas of [this.side, this.front]) {
      // the view's own label (a compare page names its run) before the world is told
      const base = canvas.dataset.label ?? canvas.getAttribute('aria-label');
      canvas.dataset.label = base;
      canvas.setAttribute('aria-label', described ? `${base}; ${described}` : base);
    }
    this.scrub.max = String(bodies.pos.length - 1);
    this.t = keepPosition * this.duration();
    this.draw();
  }

  duration() {
    if (!this.frames) return 0;
    const { time } = this.frames;
    return time[time.length - 1] - time[0];
  }

  /** The last sample at or before the replay's time t (binary search over the recorded times). */
  frameIndex() {
    if (!this.frames) return 0;
    const { time } = this.frames;
    const target = time[0] + this.t + 1e-9;
    let lo = 0;
    let hi = time.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (time[mid] <= target) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  toggle() { if (this.playing) this.pause(); else this.play(); }

  play() {
    if (!this.frames || this.playing) return;
    if (this.t >= this.duration()) this.t = 0;
    this.playing = true;
    this.playBtn.textContent = 'Pause';
    this.playBtn.setAttribute('aria-pressed', 'true');
    this.lastTick = null;
    const tick = (now) => {
      if (!this.playing) return;
      if (this.lastTick !== null) this.t += ((now - this.lastTick) / 1000) * this.speed;
      this.lastTick = now;
      if (this.t >= this.duration()) this.t = 0; // loop
      this.draw();
      this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }

  pause() {
    stopPlayback(this);
  }

  destroy() {
    this.pause();
    this.resizeObserver.disconnect();
  }

  draw() {
    const i = this.frameIndex();
    this.scrub.value = String(i);
    this.timeOut.textContent = this.frames ? `${(this.frames.time[i] - this.frames.time[0]).toFixed(2)} s` : '–';
    this.drawView(this.side, i, 'side');
    this.drawView(this.front, i, 'front');
    if (this.frames) this.root.dataset.pushesActive = String(this.acting(i).length);
  }

  /** The pushes drawn at frame i (those that acted since the previous frame). */
  acting(i) {
    if (!this.frames || !this.world.pushes.length) return [];
    const { time } = this.frames;
    return activePushes(this.world, i > 0 ? time[i - 1] : time[0], time[i]);
  }

  drawView(canvas, i, view) {
    const cssW = canvas.clientWidth || 300;
    const cssH = canvas.clientHeight || 240;
    const dpr = window.devicePixelRatio || 1;
    if (canvas.width !== Math.round(cssW * dpr) || canvas.height !== Math.round(cssH * dpr)) {
      canvas.width = Math.round(cssW * dpr);
      canvas.height = Math.round(cssH * dpr);
    }
    const ctx = canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, cssW, cssH);
    ctx.fillStyle = '#f7f9fc';
    ctx.fillRect(0, 0, cssW, cssH);
    if (!this.frames) {
      ctx.fillStyle = '#666';
      ctx.font = '13px system-ui, sans-serif';
      ctx.fillText('No recording yet', 12, 24);
      return;
    }
    const { names, pos, quat } = this.frames;
    const pose = pos[i];
    const rootIdx = this.model.index.pelvis ?? 0;
    const root = pose[rootIdx];
    // Screen mapping: 2.1 m of height fill the canvas; the view follows the pelvis and the
    // ground under it. Points are shown turned by the slope (this.tilt), gravity down.
    const scale = (cssH - 24) / 2.1;
    const groundY = cssH - 14;
    const shown = this.tilt;
    const under = shown([root[0], root[1], 0]);
    const horIdx = view === 'side' ? 0 : 1;
    const toScreen = (p) => {
      const q = shown(p);
      return [cssW / 2 + (q[horIdx] - under[horIdx]) * scale, groundY - (q[2] - under[2]) * scale];
    };
    const depth = view === 'side' ? (p) => -p[1] : (p) => p[0]; // larger = nearer the viewer

    // The ground: its profile through the pelvis (along the walking line in the side view,
    // across it in the front view), filled below; marks every 0.5 m pass by as the body walks.
    const half = cssW / 2 / scale + 0.5;
    const profile = [];
    const step = this.world.terrain ? this.world.terrain.cell : 2 * half;
    for (let d = -half; d <= half + 1e-9; d += step) {
      const x = view === 'side' ? root[0] + d : root[0];
      const y = view === 'side' ? root[1] : root[1] + d;
      profile.push(toScreen([x, y, heightAt(this.world, x, y)]));
    }
    canvas.dataset.groundPoints = String(profile.length);
    if (this.world.terrain || this.world.slopeDeg) {
      ctx.fillStyle = '#e3e7ed';
      ctx.beginPath();
      ctx.moveTo(profile[0][0], cssH);
      for (const p of profile) ctx.lineTo(p[0], p[1]);
      ctx.lineTo(profile[profile.length - 1][0], cssH);
      ctx.closePath();
      ctx.fill();
    }
    ctx.strokeStyle = '#9aa4b2';
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    profile.forEach((p, k) => (k ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])));
    ctx.stroke();
    if (view === 'side') {
      ctx.fillStyle = '#6b7685';
      ctx.font = '10px system-ui, sans-serif';
      for (let m = Math.ceil((root[0] - half) / 0.5) * 0.5; m <= root[0] + half; m += 0.5) {
        const [x, y] = toScreen([m, root[1], heightAt(this.world, m, root[1])]);
        ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x, y + 5); ctx.stroke();
        if (Math.abs(m - Math.round(m)) < 1e-6) ctx.fillText(`${Math.round(m)} m`, x + 2, y + 12);
      }
    }

    // Everything to draw, each with a depth, painted far to near.
    const items = [];
    const world = (bodyIdx, local) => addV(pose[bodyIdx], rotate(quat[i][bodyIdx], local));
    if (this.model.shapes.length) {
      for (const s of this.model.shapes) {
        const b = this.model.index[s.body];
        if (b === undefined) continue;
        const side = sideOf(s.body);
        if (s.kind === 'capsule') {
          const a = world(b, s.a); const c = world(b, s.b);
          items.push({ depth: (depth(a) + depth(c)) / 2, side, draw: (near) => capsule(ctx, toScreen(a), toScreen(c), Math.max(1.5, s.r * 2 * scale), side, near) });
        } else if (s.kind === 'sphere') {
          const c = world(b, s.c);
          items.push({ depth: depth(c), side, draw: (near) => disc(ctx, toScreen(c), Math.max(2, s.r * scale), side, near) });
        } else if (s.kind === 'box') {
          const corners = s.corners.map((p) => world(b, p));
          const d = corners.reduce((acc, p) => acc + depth(p), 0) / corners.length;
          items.push({ depth: d, side, draw: (near) => polygon(ctx, hull(corners.map(toScreen)), side, near) });
        }
      }
    } else {
      names.forEach((name, k) => {
        const parent = this.model.parents[name];
        const j = parent ? this.model.index[parent] : undefined;
        const side = sideOf(name);
        if (j !== undefined) {
          const a = pose[j]; const c = pose[k];
          items.push({ depth: (depth(a) + depth(c)) / 2, side, draw: (near) => capsule(ctx, toScreen(a), toScreen(c), 5, side, near) });
        }
        items.push({ depth: depth(pose[k]) + 1e-3, side, draw: (near) => disc(ctx, toScreen(pose[k]), name === 'head' ? 0.1 * scale : 3.5, side, near) });
      });
    }
    // Far to near; in the side view the left limbs are the far ones and are drawn paler.
    items.sort((a, b) => a.depth - b.depth);
    for (const it of items) it.draw(view !== 'side' || it.side !== 'l');

    // Ground reaction forces under each foot, 0.4 m per body weight.
    const grf = this.frames.grf;
    if (grf) {
      for (const s of ['left', 'right']) {
        const v = grf[`${s}_vertical`] && grf[`${s}_vertical`][i];
        if (!v || v <= 0.01) continue;
        const hx = (grf[`${s}_horizontal`] && grf[`${s}_horizontal`][i]) || 0;
        const foot = this.model.index[`foot_${s[0]}`] ?? names.findIndex((n) => n.includes('foot') && n.endsWith(`_${s[0]}`));
        if (foot === undefined || foot < 0) continue;
        const base = [pose[foot][0], pose[foot][1], heightAt(this.world, pose[foot][0], pose[foot][1])];
        const tip = view === 'side' ? [base[0] + hx * 0.4, base[1], base[2] + v * 0.4] : [base[0], base[1], base[2] + v * 0.4];
        arrow(ctx, toScreen(base), toScreen(tip), SIDE_COLOR[s[0]]);
      }
    }

    // The pushes acting now: an arrow whose head is at the pushed body's centre of mass.
    const acting = this.acting(i);
    for (const push of acting) {
      const b = this.model.index[push.body];
      if (b === undefined) continue;
      const { tail, head } = pushArrow(push, pose[b], quat && quat[i] ? quat[i][b] : null, rotate);
      const [a, c] = [toScreen(tail), toScreen(head)];
      if (Math.hypot(c[0] - a[0], c[1] - a[1]) < 4) {
        // across the view (a sideways push seen from the side): a ring round the body
        ctx.strokeStyle = `rgb(${PUSH_COLOR.join(', ')})`;
        ctx.lineWidth = 2;
        ctx.beginPath(); ctx.arc(c[0], c[1], 7, 0, 2 * Math.PI); ctx.stroke();
      } else {
        arrow(ctx, a, c, PUSH_COLOR, 3);
      }
      ctx.fillStyle = `rgb(${PUSH_COLOR.join(', ')})`;
      ctx.font = '11px system-ui, sans-serif';
      ctx.fillText(`${Math.round(push.newtons)} N`, a[0] + 4, a[1] - 6);
    }
    // the scale of the push arrows, while a recording has pushes
    if (view === 'side' && this.world.pushes.length) {
      const len = PUSH_LEGEND_N * PUSH_SCALE_M_PER_N * scale;
      arrow(ctx, [12, 16], [12 + len, 16], PUSH_COLOR, 3);
      ctx.fillStyle = `rgb(${PUSH_COLOR.join(', ')})`;
      ctx.font = '11px system-ui, sans-serif';
      ctx.fillText(`${PUSH_LEGEND_N} N push`, 16 + len, 20);
    }
  }
}

function sideOf(name) {
  const m = String(name || '').match(/_([lr])$/);
  return m ? m[1] : 'c';
}

function rgba(side, near, alpha = 1) {
  const [r, g, b] = SIDE_COLOR[side] || SIDE_COLOR.c;
  return `rgba(${r}, ${g}, ${b}, ${near ? alpha : alpha * 0.45})`;
}

function capsule(ctx, a, b, width, side, near) {
  ctx.strokeStyle = rgba(side, near);
  ctx.lineWidth = width;
  ctx.lineCap = 'round';
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
}

function disc(ctx, c, r, side, near) {
  ctx.fillStyle = rgba(side, near);
  ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI); ctx.fill();
}

function polygon(ctx, pts, side, near) {
  if (pts.length < 3) return;
  ctx.fillStyle = rgba(side, near);
  ctx.beginPath();
  ctx.moveTo(pts[0][0], pts[0][1]);
  for (const p of pts.slice(1)) ctx.lineTo(p[0], p[1]);
  ctx.closePath();
  ctx.fill();
}

function arrow(ctx, a, b, [r, g, bl], width = 2) {
  ctx.strokeStyle = `rgba(${r}, ${g}, ${bl}, 0.9)`;
  ctx.fillStyle = ctx.strokeStyle;
  ctx.lineWidth = width;
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  const ang = Math.atan2(b[1] - a[1], b[0] - a[0]);
  ctx.beginPath();
  ctx.moveTo(b[0], b[1]);
  ctx.lineTo(b[0] - 7 * Math.cos(ang - 0.4), b[1] - 7 * Math.sin(ang - 0.4));
  ctx.lineTo(b[0] - 7 * Math.cos(ang + 0.4), b[1] - 7 * Math.sin(ang + 0.4));
  ctx.closePath();
  ctx.fill();
}

/** Convex hull (monotone chain) of 2D points. */
export function hull(points) {
  const pts = points.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (pts.length < 3) return pts;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const lower = [];
  for (const p of pts) { while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], p) <= 0) lower.pop(); lower.push(p); }
  const upper = [];
  for (const p of pts.reverse()) { while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], p) <= 0) upper.pop(); upper.push(p); }
  upper.pop(); lower.pop();
  return lower.concat(upper);
}

