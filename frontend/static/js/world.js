// The world a recorded gait walked in, as its recording tells it (`recording.world`, written by
// worker/sim/world.py): the pushes as they acted, the slope and the uneven ground's heights near
// the walk. Shared by the 2D and the 3D replays. A recording made before worlds were recorded
// has none: a level, flat floor and no pushes.
//
// The simulation keeps its floor level and tilts gravity on a slope; the replays show the
// world as a person would see it, gravity down: every point is turned about the heading's
// lateral axis by the slope (`tilt`), so that uphill rises ahead. A slope that starts ahead of
// the walker (`slope_from` along the heading) bends the ground: level up to there, turning to
// the slope over `slope_transition_m` (gravity followed the ground under the centre of mass),
// and each point is shown over the bent ground's point under it.

/** Metres of push arrow per newton (100 N: 30 cm), the 2D and the 3D replays alike. */
export const PUSH_SCALE_M_PER_N = 0.003;
/** A longer push is drawn this long (m), its force written beside it (2D) or in the legend. */
export const PUSH_MAX_M = 1.5;
/** The force of the legend's reference arrow (N). */
export const PUSH_LEGEND_N = 100;

const FLAT = Object.freeze({
  heading: 0, slopeDeg: 0, slopeFrom: null, slopeTransition: 0, pushes: [], terrain: null, recorded: false,
});

/** The recording's world, checked and read; the flat, still world for an old recording. */
export function readWorld(world) {
  if (!world || typeof world !== 'object') return FLAT;
  const num = (v, d = 0) => (Number.isFinite(Number(v)) ? Number(v) : d);
  const pushes = (Array.isArray(world.pushes) ? world.pushes : [])
    .filter((p) => p && Array.isArray(p.force_world) && p.force_world.length === 3)
    .map((p) => ({
      body: String(p.body || 'torso'),
      start: num(p.start, num(p.time)),
      end: num(p.end, num(p.time) + num(p.duration)),
      force: p.force_world.map((v) => num(v)),
      point: Array.isArray(p.point) && p.point.length === 3 ? p.point.map((v) => num(v)) : [0, 0, 0],
      newtons: Math.hypot(...p.force_world.map((v) => num(v))),
    }));
  const t = world.terrain;
  let terrain = null;
  if (t && Array.isArray(t.heights) && t.heights.length && Array.isArray(t.heights[0])) {
    terrain = {
      heading: num(t.heading, num(world.heading)),
      cell: num(t.cell, 0.05) || 0.05,
      x0: num(t.x0),
      y0: num(t.y0),
      rows: t.heights.length,
      cols: t.heights[0].length,
      heights: t.heights,
      roughness: num(t.roughness),
    };
  }
  const ahead = Number.isFinite(Number(world.slope_from)) && world.slope_from !== null;
  return {
    heading: num(world.heading),
    slopeDeg: num(world.slope_deg),
    slopeFrom: ahead ? Number(world.slope_from) : null,
    slopeTransition: ahead ? Math.max(0, num(world.slope_transition_m)) : 0,
    startM: ahead ? num(world.slope_start_m) : 0,
    pushes,
    terrain,
    recorded: true,
  };
}

/**
 * The pushes drawn at a frame: those that acted during the sampling interval ending at the
 * frame's time `t` (after the previous frame's `tPrev`), so that a push shorter than the
 * interval still shows on the frame after it. The compiled loop applies a push over
 * [start, end).
 */
export function activePushes(world, tPrev, t) {
  return world.pushes.filter((p) => p.start < t - 1e-9 && p.end > tPrev + 1e-9);
}

/** The uneven ground's height (m) at the world point (x, y), bilinear between the recorded
 * heights, or 0 outside them (and on the flat floor). */
export function heightAt(world, x, y) {
  const t = world.terrain;
  if (!t) return 0;
  const c = Math.cos(t.heading);
  const s = Math.sin(t.heading);
  const u0 = (x * c + y * s - t.x0) / t.cell;
  const v0 = (-x * s + y * c - t.y0) / t.cell;
  const eps = 1e-6;
  if (!(u0 >= -eps && v0 >= -eps && u0 <= t.cols - 1 + eps && v0 <= t.rows - 1 + eps)) return 0;
  const u = Math.max(0, Math.min(u0, t.cols - 1));
  const v = Math.max(0, Math.min(v0, t.rows - 1));
  const j = Math.max(0, Math.min(Math.floor(u), t.cols - 2));
  const i = Math.max(0, Math.min(Math.floor(v), t.rows - 2));
  const at = (r, k) => t.heights[Math.min(r, t.rows - 1)][Math.min(k, t.cols - 1)];
  const fu = Math.min(1, u - j);
  const fv = Math.min(1, v - i);
  return (1 - fv) * ((1 - fu) * at(i, j) + fu * at(i, j + 1)) + fv * ((1 - fu) * at(i + 1, j) + fu * at(i + 1, j + 1));
}

/** The ground's slope (rad) at `along` metres along the heading (the simulation's coordinate):
 * the slope everywhere, or, with a slope ahead, level up to slopeFrom and turning linearly to
 * it over slopeTransition. */
export function slopeAt(world, along) {
  const a = (world.slopeDeg * Math.PI) / 180;
  if (world.slopeFrom === null || world.slopeFrom === undefined) return a;
  const u = along - world.slopeFrom;
  if (u <= 0) return 0;
  const L = world.slopeTransition;
  return u >= L ? a : (a * u) / L;
}

/** Where the ground's point at `along` is shown: [distance along the heading, height], the
 * ground's own length integrated over its slope (slopeAt). */
export function groundAt(world, along) {
  const a = (world.slopeDeg * Math.PI) / 180;
  if (!a) return [along, 0];
  if (world.slopeFrom === null || world.slopeFrom === undefined) return [along * Math.cos(a), along * Math.sin(a)];
  const from = world.slopeFrom;
  const L = world.slopeTransition;
  const u = along - from;
  if (u <= 0) return [along, 0];
  const k = L > 0 ? a / L : 0;
  const bend = (v) => (k ? [Math.sin(k * v) / k, (1 - Math.cos(k * v)) / k] : [0, 0]);
  if (u <= L) {
    const [x, z] = bend(u);
    return [from + x, z];
  }
  const [x, z] = bend(L);
  return [from + x + (u - L) * Math.cos(a), z + (u - L) * Math.sin(a)];
}

/** A function taking a simulated point [x, y, z] to the shown one: over the ground's point
 * under it (groundAt), turned about the heading's lateral axis by the slope there, uphill
 * rising ahead (the identity on level ground). */
export function tilt(world) {
  if (!world.slopeDeg) return (p) => p;
  const [fx, fy] = [Math.cos(world.heading), Math.sin(world.heading)];
  return (p) => {
    const along = p[0] * fx + p[1] * fy;
    const across = -p[0] * fy + p[1] * fx;
    const th = slopeAt(world, along);
    const [g, h] = groundAt(world, along);
    const a2 = g - p[2] * Math.sin(th);
    const z2 = h + p[2] * Math.cos(th);
    return [a2 * fx - across * fy, a2 * fy + across * fx, z2];
  };
}

/** The push's arrow: its tail and head (world, m), the head at the body's centre of mass and
 * the tail where the force comes from, PUSH_SCALE_M_PER_N long per newton up to PUSH_MAX_M. */
export function pushArrow(push, bodyPos, bodyQuat, rotate) {
  const head = bodyQuat ? rotate(bodyQuat, push.point).map((v, k) => v + bodyPos[k]) : bodyPos.slice();
  const len = Math.min(push.newtons * PUSH_SCALE_M_PER_N, PUSH_MAX_M);
  const unit = push.newtons > 0 ? push.force.map((f) => f / push.newtons) : [0, 0, 0];
  return { tail: head.map((v, k) => v - unit[k] * len), head, length: len };
}

/** One line on what the world holds, for a note or a text alternative ('' when nothing). */
export function describeWorld(world) {
  const parts = [];
  if (world.slopeDeg) {
    const ahead = world.slopeFrom !== null && world.slopeFrom !== undefined && world.startM
      ? ` from ${world.startM.toFixed(1)} m ahead` : '';
    parts.push(`a ${Math.abs(world.slopeDeg).toFixed(1)}° ${world.slopeDeg > 0 ? 'uphill' : 'downhill'} slope${ahead}`);
  }
  if (world.terrain) parts.push(`uneven ground (SD ${(world.terrain.roughness * 100).toFixed(1)} cm)`);
  if (world.pushes.length) {
    const list = world.pushes.map((p) => `${Math.round(p.newtons)} N on the ${p.body} at ${p.start.toFixed(2)} s`);
    parts.push(`${world.pushes.length === 1 ? 'a push' : `${world.pushes.length} pushes`} (${list.join('; ')})`);
  }
  return parts.join(', ');
}
