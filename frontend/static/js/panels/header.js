// The run page's header: title, state, progress, the run's settings, and the actions the API
// offers this viewer (RunOut.allowed_actions; nothing is re-derived here).
import { ApiError, api, may, normalizeRun } from '../api.js';
import { h, replace, saveBlob, toast } from '../dom.js';
import * as fmt from '../format.js';
import { stateBadge } from '../badge.js';
import { navigate } from '../router.js';

const STATE_ACTIONS = [
  { name: 'pause', label: 'Pause' },
  { name: 'resume', label: 'Resume', primary: true },
  { name: 'cancel', label: 'Cancel', danger: true, confirm: (run) => `Cancel run #${run.id}? It cannot be resumed afterwards.` },
];

/**
 * getRun() is the page's current run; onChanged(run) is called with the run an action returned.
 */
export function headerPanel({ getRun, runId, readOnly, onChanged }) {
  const run0 = getRun();
  const badgeSlot = h('span', { class: 'badge-slot', id: 'run-state' });
  const nameSpan = h('span', { class: 'run-name', id: 'run-name' });
  const liveDot = h('span', { class: 'live-status', id: 'live-status', 'aria-live': 'polite' });
  const progress = h('progress', { id: 'run-progress', max: '1', value: '0', aria: { label: 'Generations done' } });
  const progressText = h('span', { class: 'small', id: 'run-progress-text' });
  const bestText = h('span', { class: 'small', id: 'run-best' });
  const meta = h('dl', { class: 'meta' });
  const errorLine = h('p', { class: 'run-error', role: 'alert' });
  const actions = readOnly ? null : h('div', { class: 'toolbar', role: 'toolbar', 'aria-label': 'Run actions', id: 'run-actions' });
  // the owner's state buttons stay on the page (disabled) once the run has ended
  const changes = may(run0, 'share') || STATE_ACTIONS.some((a) => may(run0, a.name));

  const element = h('section', { class: 'run-head panel' },
    h('div', { class: 'run-title' },
      h('h1', {}, `Run #${run0.id}`, nameSpan),
      badgeSlot, liveDot),
    h('div', { class: 'progress-line' }, progress, progressText, bestText),
    errorLine,
    meta,
    readOnly ? h('p', { class: 'muted small', text: 'Shared read-only view.' }) : null,
    actions);

  function button(name, label, enabled, onClick, extra = {}) {
    return h('button', { type: 'button', class: ['btn', extra.primary ? 'primary' : '', extra.danger ? 'danger' : ''], dataset: { action: name }, disabled: !enabled, text: label, on: { click: onClick } });
  }

  async function act(name) {
    try {
      const run = normalizeRun(await api.action(runId, name));
      toast(`Run #${run.id}: ${run.state}`);
      onChanged(run);
    } catch (err) {
      toast(err instanceof ApiError ? err.message : String(err), 'error');
    }
  }

  async function download(kind) {
    const run = getRun();
    try {
      const res = kind === 'best' ? await api.bestParams(runId)
        : kind === 'mot' || kind === 'sto' ? await api.opensim(runId, kind)
          : await api.exportHistory(runId, kind);
      const disposition = res.headers.get('content-disposition') || '';
      const m = disposition.match(/filename="?([^";]+)"?/);
      const fallback = kind === 'best' ? `run-${run.id}-best.json`
        : kind === 'mot' || kind === 'sto' ? `run-${run.id}.${kind}` : `run-${run.id}-generations.${kind}`;
      saveBlob(await res.blob(), m ? m[1] : fallback);
    } catch (err) {
      toast(`Download failed: ${err.message}`, 'error');
    }
  }

  // The buttons are rebuilt only when one of them changes: rebuilt on every generation of a
  // fast run, a button would be replaced between a press and its release, and the click lost.
  let actionsKey = null;
  function renderActions(run) {
    const hasBest = run.bestCost !== null && run.bestCost !== undefined;
    const key = JSON.stringify([STATE_ACTIONS.map((a) => may(run, a.name)), may(run, 'clone'), hasBest]);
    if (key === actionsKey) return;
    actionsKey = key;
    const list = [];
    if (changes) {
      for (const a of STATE_ACTIONS) {
        list.push(button(a.name, a.label, may(run, a.name), () => {
          if (a.confirm && !window.confirm(a.confirm(getRun()))) return;
          act(a.name);
        }, a));
      }
    }
    if (may(run, 'clone')) list.push(button('clone', 'Clone…', true, () => navigate(`/new?clone=${run.id}`)));
    list.push(
      button('download-best', 'Download parameters', hasBest, () => download('best')),
      button('download-csv', 'Download CSV', true, () => download('csv')),
      button('download-json', 'Download JSON', true, () => download('json')),
      // the latest recorded best gait for OpenSim or SCONE: joint angles, muscle activations
      button('download-mot', 'OpenSim motion (.mot)', hasBest, () => download('mot')),
      button('download-sto', 'OpenSim activations (.sto)', hasBest, () => download('sto')));
    replace(actions, list);
  }

  function update() {
    const run = getRun();
    replace(badgeSlot, stateBadge(run.state));
    nameSpan.textContent = run.name ? ` ${run.name}` : '';
    const max = run.maxGenerations || 0;
    progress.max = String(Math.max(1, max));
    progress.value = String(Math.min(run.generation || 0, Math.max(1, max)));
    progressText.textContent = `generation ${run.generation ?? 0} of ${max || '–'}`;
    bestText.textContent = run.bestCost !== null && run.bestCost !== undefined
      ? `best cost ${fmt.cost(run.bestCost)}${run.bestGeneration !== null && run.bestGeneration !== undefined ? ` (generation ${run.bestGeneration})` : ''}` : 'no cost yet';
    errorLine.textContent = run.error ? `Error: ${run.error}` : '';
    const items = [
      ['Preset', run.preset || '–'],
      ['Gait', `${run.gait}, ${run.planar ? 'planar' : '3D'}`],
      ['Target speed', fmt.withUnit(run.targetSpeed, 'm/s')],
      ['Effort model', fmt.EFFORT_LABELS[run.effort] || run.effort || '–'],
      ['Objective', fmt.OBJECTIVE_LABELS[run.objective] || run.objective || '–'],
      ...(run.stages && run.stages.length > 1 ? [['Stage', stageText(run)]] : []),
      ['Warm start', warmStartText(run.warmStart, readOnly)],
      ['Model revision', String(run.model ?? 1)],
      ['Body', bodyText(run.body)],
      ...(run.robust ? [['Robust objective', robustText(run.robust)]] : []),
      ['World', worldText(run.world)],
      ['Duration', fmt.withUnit(run.duration, 's', 1)],
      ['Population', run.popsize ?? '–'],
      ['Seed', run.seed ?? '–'],
      ['Owner', run.ownerName || '–'],
      ['Created', fmt.dateTime(run.createdAt)],
    ];
    if (run.stopReason) items.push(['Stopped by', run.stopReason]);
    if (run.parentId) items.push(['Cloned from', readOnly ? `#${run.parentId}` : h('a', { href: `/runs/${run.parentId}`, text: `#${run.parentId}` })]);
    if (run.codeVersion) items.push(['Code', run.codeVersion]);
    replace(meta, items.map(([k, v]) => h('div', {}, h('dt', { text: k }), h('dd', {}, v))));
    if (actions) renderActions(run);
  }

  function status(s) {
    liveDot.textContent = { connecting: 'connecting…', live: '● live', reconnecting: 'reconnecting…', closed: '' }[s] ?? s;
    liveDot.dataset.status = s;
  }

  return { element, update, status };
}

/** A what-if body in words: what differs from the preset's. */
export function bodyText(body) {
  if (!body) return 'the preset’s';
  const parts = [];
  for (const [name, factor] of Object.entries(body.strength || {})) parts.push(`${name.replace(/_/g, ' ')} at ${Math.round(factor * 100)} %`);
  if (body.stature != null) parts.push(`stature ${body.stature} m`);
  if (body.mass != null) parts.push(`mass ${body.mass} kg`);
  if (body.extra_mass_torso) parts.push(`+${body.extra_mass_torso} kg on the torso`);
  if (body.extra_mass_legs) parts.push(`+${body.extra_mass_legs} kg on each leg`);
  return parts.length ? `changed: ${parts.join(', ')}` : 'the preset’s';
}

const AXES = { heading: [['forward', 'backward'], ['left', 'right'], ['up', 'down']] };

/** A push in words: "80 N forward at 0.2 s for 0.1 s on the torso". */
function pushText(p) {
  const n = (v) => String(Math.round(v * 1000) / 1000);
  const nonzero = p.force.map((f, i) => [f, i]).filter(([f]) => f !== 0);
  let force;
  if (p.frame !== 'world' && nonzero.length === 1) {
    const [f, i] = nonzero[0];
    force = `${n(Math.abs(f))} N ${AXES.heading[i][f > 0 ? 0 : 1]}`;
  } else {
    force = `(${p.force.map(n).join(', ')}) N${p.frame === 'world' ? ' in the world frame' : ''}`;
  }
  return `${force} at ${n(p.time)} s for ${n(p.duration)} s on the ${(p.body || 'torso').replace(/_/g, ' ')}`;
}

/** A run's world in words: its pushes, slope, ground and noise ("level floor" for none). */
export function worldText(world) {
  const parts = [];
  if (world?.pushes?.length) parts.push(`${world.pushes.length === 1 ? 'a push' : `${world.pushes.length} pushes`}: ${world.pushes.map(pushText).join(', ')}`);
  if (world?.slope_deg) parts.push(`${Math.abs(world.slope_deg)}° ${world.slope_deg > 0 ? 'uphill' : 'downhill'}${world.slope_start_m ? ` from ${world.slope_start_m} m ahead` : ''}`);
  if (world?.terrain?.roughness) parts.push(`uneven ground, SD ${world.terrain.roughness} m (seed ${world.terrain.seed ?? 0})`);
  const noise = [];
  if (world?.sensor_noise) noise.push(`sensor noise ${world.sensor_noise}`);
  if (world?.motor_noise) noise.push(`motor noise ${world.motor_noise}`);
  if (noise.length) parts.push(`${noise.join(', ')} (seed ${world.noise_seed ?? 0})`);
  return parts.length ? parts.join('; ') : 'level floor, no pushes or noise';
}

/** The robust objective in words: K worlds and what they hold. */
export function robustText(robust) {
  const mix = robust.mix || {};
  const parts = [];
  if (mix.push_force_n) parts.push(`pushes ${mix.push_force_n[0]}–${mix.push_force_n[1]} N`);
  if (mix.slope_deg) parts.push(`slopes ±${mix.slope_deg}°${mix.slope_start_m ? ` from ${mix.slope_start_m} m ahead` : ''}`);
  if (mix.mass_fraction) parts.push(`mass ±${Math.round(mix.mass_fraction * 100)} %`);
  if (mix.timesteps) parts.push(`steps ${mix.timesteps.map((t) => `${t * 1000} ms`).join(' / ')}`);
  if (mix.sensor_noise) parts.push(`sensor noise ${mix.sensor_noise}`);
  if (mix.motor_noise) parts.push(`motor noise ${mix.motor_noise}`);
  const pool = robust.quantile == null ? 'mean' : `${robust.quantile} quantile`;
  const how = `${pool}${robust.nominal === false ? '' : ', one unperturbed'}${robust.stratified ? ', stratified' : ''}`;
  return `${robust.k} rollouts a candidate (${how})${parts.length ? `: ${parts.join(', ')}` : ''}`;
}

/** How a run's warm start reads on its page: a library controller, a run's best, or values. */
function warmStartText(warm, readOnly) {
  if (!warm) return 'none (the preset’s initial values)';
  if (warm.controller) return `gait library: ${warm.controller}`;
  if (warm.run_id) {
    return readOnly ? `best of run #${warm.run_id}`
      : h('span', {}, 'best of run ', h('a', { href: `/runs/${warm.run_id}`, text: `#${warm.run_id}` }));
  }
  if (warm.values) return `given values (${Object.keys(warm.values).length} parameters)`;
  return '–';
}

/** "2 of 5: paper 10 s" (the run's stage, counted from 1), and its template when it has one. */
function stageText(run) {
  const current = run.stages.find((s) => s.index === run.stage);
  const text = `${run.stage + 1} of ${run.stages.length}${current ? `: ${current.name}` : ''}`;
  return run.template ? `${text} (template ${run.template})` : text;
}
