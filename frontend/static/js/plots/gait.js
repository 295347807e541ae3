// Gait plots of the current best over the normalized gait cycle, against human bands:
// joint and pelvis angles, vertical GRF, muscle activations, metabolic power per muscle.
import { COLORS, CONFIG, SIDE_DASH, SIDE_PATTERN, axis, baseLayout, describe, extent, plotly } from './common.js';

export const GAIT_SIGNALS = [
  // hip and pelvis drawn in the gait lab's pelvis frame (`data`), as the bands were measured
  // (docs/model.md); a recording made before those signals existed shows the model's own frame
  { key: 'hip_flexion_deg', data: 'hip_flexion_lab_deg', title: 'Hip flexion (+) / extension', unit: 'angle (deg)' },
  { key: 'knee_flexion_deg', title: 'Knee flexion (+)', unit: 'angle (deg)' },
  { key: 'ankle_dorsiflexion_deg', title: 'Ankle dorsiflexion (+) / plantarflexion', unit: 'angle (deg)' },
  { key: 'pelvis_tilt_deg', data: 'pelvis_tilt_lab_deg', title: 'Pelvis tilt (+ posterior)', unit: 'angle (deg)' },
  { key: 'pelvis_list_deg', title: 'Pelvis list (+ toward the leg)', unit: 'angle (deg)', planar: false },
  { key: 'pelvis_rotation_deg', title: 'Pelvis rotation (+ forward)', unit: 'angle (deg)', planar: false },
  { key: 'grf_vertical_bw', title: 'Vertical ground reaction force', unit: 'force (body weights)' },
];

export const MUSCLES = ['SOL', 'TA', 'GAS', 'VAS', 'HAM', 'RF', 'GLU', 'HFL'];
export const MUSCLE_NAMES = {
  SOL: 'soleus', TA: 'tibialis anterior', GAS: 'gastrocnemius', VAS: 'vasti', HAM: 'hamstrings',
  RF: 'rectus femoris', GLU: 'gluteus', HFL: 'hip flexors',
};

const percent = Array.from({ length: 101 }, (_, i) => i);

/** The band's traces (edges as a filled area, mean dashed); showlegend on the first plot only. */
export function bandTraces(band, name, showlegend) {
  if (!band) return [];
  const x = band.x;
  return [
    { type: 'scatter', mode: 'lines', x, y: band.max, line: { width: 0 }, hoverinfo: 'skip', showlegend: false, legendgroup: 'human' },
    {
      type: 'scatter', mode: 'lines', x, y: band.min, fill: 'tonexty', fillcolor: COLORS.human,
      line: { width: 0 }, name, legendgroup: 'human', showlegend, hoverinfo: 'skip',
    },
    {
      type: 'scatter', mode: 'lines', x, y: band.mean, line: { color: COLORS.humanLine, width: 1.2, dash: 'dash' },
      name: 'human mean', legendgroup: 'human', showlegend: false,
    },
  ];
}

function sideTraces(cycle, key, showlegend, extra = {}) {
  const out = [];
  for (const side of ['right', 'left']) {
    const s = cycle && cycle[side] && cycle[side][key];
    if (!s || !Array.isArray(s.mean)) continue;
    out.push({
      type: 'scatter', mode: 'lines', x: percent.slice(0, s.mean.length), y: s.mean,
      name: `simulation, ${side}`, legendgroup: side, showlegend,
      line: { color: COLORS[side], width: 2, dash: SIDE_DASH[side] },
      ...extra,
    });
  }
  return out;
}

export function bandFor(bands, key) {
  if (!bands || !bands.vars || !bands.vars[key]) return null;
  const v = bands.vars[key];
  return { x: bands.percent, min: v.min, mean: v.mean, max: v.max };
}

/**
 * Renders one plot per gait signal into `container` (a grid); keeps the same divs on updates so
 * Plotly.react only redraws what changed.
 */
export async function renderGaitPlots(container, cycle, bands, { planar = false } = {}) {
  return drawGaitPlots(container, cycle, bands, null, { planar });
}

// the source gait of a comparison: one colour apart from the two legs', its legs by dash
const SOURCE_COLOR = '#5b4b8a';

/**
 * The gait plots with another gait overlaid: `source` is {cycle, name} (a warm-started run's
 * source controller or run, named in the legend), drawn under the run's own lines.
 */
export async function renderGaitPlotsAgainst(container, cycle, bands, source, { planar = false } = {}) {
  return drawGaitPlots(container, cycle, bands, source && source.cycle ? source : null, { planar });
}

function sourceTraces(source, key, showlegend) {
  const out = [];
  for (const side of ['right', 'left']) {
    const s = source.cycle[side] && source.cycle[side][key];
    if (!s || !Array.isArray(s.mean)) continue;
    out.push({
      type: 'scatter', mode: 'lines', x: percent.slice(0, s.mean.length), y: s.mean,
      name: `${source.name}, ${side}`, legendgroup: `source-${side}`, showlegend,
      line: { color: SOURCE_COLOR, width: 1.6, dash: side === 'right' ? 'dash' : 'dashdot' },
    });
  }
  return out;
}

/** The plot of one gait-cycle signal in `container` (made on first use, inside its own item). */
export function gaitSlot(container, sig, idPrefix, label) {
  let div = container.querySelector(`[data-signal="${sig.key}"]`);
  if (!div) {
    div = document.createElement('div');
    div.className = 'plot gait-plot';
    div.dataset.signal = sig.key;
    div.id = `${idPrefix}-${sig.key}`;
    div.setAttribute('role', 'img');
    div.setAttribute('aria-label', label);
    const item = document.createElement('div');
    item.className = 'gait-item';
    item.dataset.item = sig.key;
    item.append(div);
    container.append(item);
  }
  return div;
}

async function drawGaitPlots(container, cycle, bands, source, { planar = false } = {}) {
  const P = plotly();
  const signals = GAIT_SIGNALS.filter((s) => !(planar && s.planar === false));
  const jobs = [];
  signals.forEach((sig, i) => {
    const div = gaitSlot(container, sig, 'gait', `${sig.title} over the gait cycle, simulation against human reference`);
    const band = bandFor(bands, sig.key);
    const key = sig.data && hasSignal(cycle, sig.data) ? sig.data : sig.key;
    const sourceKey = source && sig.data && hasSignal(source.cycle, sig.data) ? sig.data : sig.key;
    const traces = [
      ...bandTraces(band, bands ? bands.source : '', true),
      ...(source ? sourceTraces(source, sourceKey, true) : []),
      ...sideTraces(cycle, key, true),
    ];
    div.dataset.hasSource = source ? 'true' : 'false';
    div.dataset.hasBand = band ? 'true' : 'false';
    const layout = baseLayout({
      title: { text: sig.title, x: 0, xanchor: 'left', font: { size: 13 } },
      xaxis: axis('gait cycle (%)', { range: [0, 100], dtick: 20 }),
      yaxis: axis(sig.unit),
      margin: { l: 58, r: 10, t: 32, b: 40 },
      legend: { orientation: 'h', x: 0, y: -0.28, xanchor: 'left', yanchor: 'top', font: { size: 10 } },
      height: 300,
      uirevision: sig.key,
    });
    jobs.push(P.react(div, traces, layout, { ...CONFIG, responsive: true })
      .then(() => describe(div, gaitSummary(sig, cycle, band, source, sourceKey), 'gait cycle (%)')));
    if (i === 0) div.dataset.first = 'true';
  });
  for (const div of container.querySelectorAll('[data-signal]')) {
    if (!signals.some((s) => s.key === div.dataset.signal)) { P.purge(div); div.closest('.gait-item').remove(); }
  }
  await Promise.all(jobs);
}

const fmt1 = (v) => (Math.abs(v) >= 10 ? v.toFixed(0) : v.toFixed(1));

/** "Knee flexion: right leg 5 to 60 angle (deg), left leg …; human mean 3 to 58." */
function gaitSummary(sig, cycle, band, source = null, sourceKey = sig.key) {
  const unit = sig.unit.replace(/^.*\((.*)\)$/, '$1');
  const parts = [];
  for (const side of ['right', 'left']) {
    const e = extent(cycle && cycle[side] && cycle[side][sig.key] && cycle[side][sig.key].mean);
    if (e) parts.push(`${side} leg from ${fmt1(e.min)} to ${fmt1(e.max)} ${unit}`);
  }
  for (const side of source ? ['right', 'left'] : []) {
    const s = source.cycle[side] && source.cycle[side][sourceKey];
    const e = extent(s && s.mean);
    if (e) parts.push(`${source.name}, ${side} leg, from ${fmt1(e.min)} to ${fmt1(e.max)} ${unit}`);
  }
  const human = band ? extent(band.mean) : null;
  if (human) parts.push(`human mean from ${fmt1(human.min)} to ${fmt1(human.max)} ${unit}`);
  if (!parts.length) return `${sig.title}: no data yet.`;
  return `${sig.title}: ${parts.join('; ')}.`;
}

/**
 * The recording's raw signals of one kind per muscle and side over time, shaped like a gait
 * cycle average ({right|left: {KEY_M: {mean}}}), for a recording without a complete stride.
 */
export function overTime(trajectories, kind, prefix) {
  const muscles = trajectories && trajectories.muscles;
  const series = muscles && muscles[kind];
  if (!series || !Array.isArray(trajectories.time)) return null;
  const out = { right: {}, left: {}, x: trajectories.time };
  for (const m of MUSCLES) {
    for (const [side, s] of [['right', 'r'], ['left', 'l']]) {
      const y = series[`${m}_${s}`];
      if (Array.isArray(y)) out[side][`${prefix}${m}`] = { mean: y };
    }
  }
  return out;
}

/**
 * Each muscle's activation over the gait cycle, small multiples in one figure; over time when
 * the recording has no complete stride (trajectories given).
 */
export async function renderActivations(div, cycle, trajectories = null) {
  const P = plotly();
  div.classList.remove('empty');
  div.querySelector('.plot-empty')?.remove();
  let muscles = MUSCLES.filter((m) => hasSignal(cycle, `activation_${m}`));
  let xTitle = 'gait cycle (%)';
  let xRange = [0, 100];
  let title = 'Muscle activation over the gait cycle';
  if (!muscles.length && trajectories) {
    const raw = overTime(trajectories, 'activation', 'activation_');
    if (raw) {
      cycle = raw;
      muscles = MUSCLES.filter((m) => hasSignal(cycle, `activation_${m}`));
      const t = raw.x;
      xTitle = 'time (s)';
      xRange = [t[0], t[t.length - 1]];
      title = 'Muscle activation over time (the recording has no complete stride)';
    }
  }
  const cols = div.clientWidth && div.clientWidth < 560 ? 2 : 4;
  const rows = Math.max(1, Math.ceil(muscles.length / cols));
  const traces = [];
  const layout = baseLayout({
    title: { text: title, x: 0, xanchor: 'left', font: { size: 14 } },
    grid: { rows, columns: cols, pattern: 'independent', xgap: 0.08, ygap: 0.28 },
    height: 170 * rows + 136,
    margin: { l: 56, r: 12, t: 56, b: 90 },
    legend: { orientation: 'h', x: 0, y: -70 / (170 * rows + 110), xanchor: 'left', yanchor: 'top', font: { size: 11 } },
    annotations: [],
    hovermode: 'closest',
    uirevision: 'activations',
  });
  muscles.forEach((m, i) => {
    const n = i + 1;
    const ax = n === 1 ? '' : String(n);
    for (const trace of sideTraces(cycle, `activation_${m}`, i === 0)) {
      const x = cycle.x || trace.x;
      traces.push({ ...trace, x, xaxis: `x${ax}`, yaxis: `y${ax}` });
    }
    const row = Math.floor(i / cols);
    const col = i % cols;
    layout[`xaxis${ax}`] = axis(row === rows - 1 ? xTitle : '', cycle.x ? { range: xRange } : { range: xRange, dtick: 25 });
    layout[`yaxis${ax}`] = axis(col === 0 ? 'activation (0–1)' : '', { range: [0, 1.02], dtick: 0.5 });
    layout.annotations.push({
      text: `<b>${m}</b> ${MUSCLE_NAMES[m]}`, showarrow: false, xref: `x${ax} domain`, yref: `y${ax} domain`,
      x: 0, y: 1.02, xanchor: 'left', yanchor: 'bottom', font: { size: 11 },
    });
  });
  div.dataset.muscles = String(muscles.length);
  if (!muscles.length) { emptyPlot(div, 'No muscle activations recorded yet.'); return; }
  await P.react(div, traces, layout, CONFIG);
  const peaks = muscles.map((m) => {
    const e = extent(['right', 'left'].flatMap((side) => (cycle[side] && cycle[side][`activation_${m}`] && cycle[side][`activation_${m}`].mean) || []));
    return e ? `${m} ${e.max.toFixed(2)}` : null;
  }).filter(Boolean);
  describe(div, `Peak activation per muscle (0–1): ${peaks.join(', ')}.`, xTitle);
}

/** Replaces a plot by a line of text (no data yet). */
function emptyPlot(div, text) {
  if (window.Plotly) window.Plotly.purge(div);
  document.getElementById(`${div.id}-text`)?.remove();
  div.removeAttribute('aria-describedby');
  div.replaceChildren(Object.assign(document.createElement('p'), { className: 'muted plot-empty', textContent: text }));
  div.classList.add('empty');
}

/**
 * Mean metabolic power of each muscle over the gait cycle (W), right and left; over the whole
 * recording when it has no complete stride (trajectories given).
 */
export async function renderMetabolic(div, cycle, trajectories = null) {
  const P = plotly();
  div.classList.remove('empty');
  div.querySelector('.plot-empty')?.remove();
  let muscles = MUSCLES.filter((m) => hasSignal(cycle, `metabolic_power_${m}`));
  let title = 'Metabolic power per muscle (mean over the gait cycle)';
  if (!muscles.length && trajectories) {
    const raw = overTime(trajectories, 'metabolic_power', 'metabolic_power_');
    if (raw) {
      cycle = raw;
      muscles = MUSCLES.filter((m) => hasSignal(cycle, `metabolic_power_${m}`));
      title = 'Metabolic power per muscle (mean over the recording: no complete stride)';
    }
  }
  const traces = ['right', 'left'].map((side) => ({
    type: 'bar', name: `${side} leg`, x: muscles,
    y: muscles.map((m) => mean(cycle[side] && cycle[side][`metabolic_power_${m}`] && cycle[side][`metabolic_power_${m}`].mean)),
    marker: { color: COLORS[side], pattern: { shape: SIDE_PATTERN[side], fgcolor: '#ffffff', size: 6 } },
    hovertemplate: '%{x}: %{y:.1f} W<extra>%{fullData.name}</extra>',
  }));
  const layout = baseLayout({
    title: { text: title, x: 0, xanchor: 'left', font: { size: 14 } },
    barmode: 'group',
    xaxis: axis('muscle', { tickvals: muscles, ticktext: muscles.map((m) => `${m}`) }),
    yaxis: axis('metabolic power (W)', { rangemode: 'tozero' }),
    hovermode: 'closest',
    uirevision: 'metabolic',
  });
  div.dataset.muscles = String(muscles.length);
  if (!muscles.length) { emptyPlot(div, 'No metabolic power recorded yet.'); return; }
  await P.react(div, traces, layout, CONFIG);
  const totals = traces.map((t) => `${t.name} ${t.y.reduce((a, v) => a + (Number.isFinite(v) ? v : 0), 0).toFixed(0)} W in all`);
  let top = null;
  for (const t of traces) t.y.forEach((v, i) => { if (Number.isFinite(v) && (!top || v > top.v)) top = { v, m: muscles[i], side: t.name }; });
  describe(div, `Metabolic power: ${totals.join(', ')}${top ? `; the most, ${top.v.toFixed(0)} W, in ${top.m} (${top.side})` : ''}.`, 'muscle');
}

function hasSignal(cycle, key) {
  return ['right', 'left'].some((side) => cycle && cycle[side] && cycle[side][key] && Array.isArray(cycle[side][key].mean));
}

function mean(values) {
  if (!Array.isArray(values) || !values.length) return null;
  let s = 0;
  let n = 0;
  for (const v of values) if (Number.isFinite(v)) { s += v; n += 1; }
  return n ? s / n : null;
}
