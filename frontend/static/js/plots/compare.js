// Several runs on one chart (the compare page): each run's cost curve (its best per generation,
// or one term of the best's cost) and step size, and each run's best gait cycle over the human
// bands. One colour per run, and one dash style per run as well, so that runs are told apart
// without colour too.
import { CONFIG, axis, baseLayout, describe, extent, generationAxis, legendBelow, plotly, positive } from './common.js';
import { TERM_LABELS, TERM_ORDER } from './cost.js';
export { TERM_LABELS }; // the run page's term names, for the compare page's term choice
import { bandFor, bandTraces, gaitSlot } from './gait.js';
import { cost as fmtCost } from '../format.js';

// ≥ 3:1 contrast against white each, and apart from the grey of the human band
export const RUN_COLORS = ['#1d4e89', '#c25400', '#137a5c', '#b8237f', '#6a3d9a', '#6f7000', '#00778a', '#8c564b'];
export const RUN_DASHES = ['solid', 'dash', 'dot', 'dashdot', 'longdash', 'longdashdot', '6px,3px,1px,3px', '1px,4px'];

export const runColor = (i) => RUN_COLORS[i % RUN_COLORS.length];
export const runDash = (i) => RUN_DASHES[i % RUN_DASHES.length];

/** The cost terms found in the runs' histories, in the run page's order. */
export function termsOf(runs) {
  const seen = new Set();
  for (const r of runs) for (const p of r.history.items) for (const k of Object.keys(p.breakdown || {})) seen.add(k);
  return [...TERM_ORDER.filter((t) => seen.has(t)), ...[...seen].filter((t) => !TERM_ORDER.includes(t)).sort()];
}

/** A run's name in a legend: "#3 name". */
export function runLabel(run) {
  return run.name ? `#${run.id} ${run.name}` : `#${run.id}`;
}

/**
 * The runs' cost per generation on a log scale: `term` null for the generation's best cost,
 * else that term of the best's cost.
 */
export async function renderCostOverlay(div, runs, term = null) {
  const P = plotly();
  const traces = runs.map((r, i) => ({
    type: 'scatter', mode: 'lines', name: runLabel(r.run),
    x: r.history.items.map((p) => p.index),
    y: r.history.items.map((p) => positive(term ? (p.breakdown || {})[term] : p.best_cost)),
    line: { color: runColor(i), width: 2, dash: runDash(i) },
  }));
  const longest = Math.max(1, ...runs.map((r) => r.history.total));
  const what = term ? `best's ${TERM_LABELS[term] || term} term` : 'best cost';
  await P.react(div, traces, baseLayout({
    title: { text: term ? `Cost term per generation: ${TERM_LABELS[term] || term}` : 'Best cost per generation', x: 0, xanchor: 'left', font: { size: 14 } },
    xaxis: generationAxis(longest),
    yaxis: axis(`${what} (log scale)`, { type: 'log', exponentformat: 'power' }),
    legend: legendBelow(div, 380, { t: 36, b: 48 }),
    margin: { l: 60, r: 16, t: 36, b: 48 },
  }), CONFIG);
  const parts = runs.map((r) => {
    const e = extent(r.history.items.map((p) => (term ? (p.breakdown || {})[term] : p.best_cost)));
    return e ? `${runLabel(r.run)} from ${fmtCost(e.first)} to ${fmtCost(e.last)} over ${r.history.total} generations` : `${runLabel(r.run)} no generation yet`;
  });
  describe(div, `${what[0].toUpperCase()}${what.slice(1)}: ${parts.join('; ')}.`, 'generation');
}

/** The runs' CMA-ES step size per generation. */
export async function renderSigmaOverlay(div, runs) {
  const P = plotly();
  const traces = runs.map((r, i) => ({
    type: 'scatter', mode: 'lines', name: runLabel(r.run),
    x: r.history.items.map((p) => p.index), y: r.history.items.map((p) => positive(p.sigma)),
    line: { color: runColor(i), width: 1.8, dash: runDash(i) },
  }));
  await P.react(div, traces, baseLayout({
    title: { text: 'CMA-ES step size σ (normalized)', x: 0, xanchor: 'left', font: { size: 14 } },
    xaxis: generationAxis(Math.max(1, ...runs.map((r) => r.history.total))),
    yaxis: axis('σ (log scale)', { type: 'log', exponentformat: 'power' }),
    legend: legendBelow(div, 280, { t: 36, b: 48 }),
    showlegend: true,
  }), CONFIG);
  const parts = runs.map((r) => {
    const e = extent(r.history.items.map((p) => p.sigma));
    return e ? `${runLabel(r.run)} from ${e.first.toPrecision(3)} to ${e.last.toPrecision(3)}` : `${runLabel(r.run)} none yet`;
  });
  describe(div, `Step size σ: ${parts.join('; ')}.`, 'generation');
}

// the signals compared against the bands; hip and pelvis in the gait lab's frame when recorded
export const COMPARED_SIGNALS = [
  { key: 'hip_flexion_deg', data: 'hip_flexion_lab_deg', title: 'Hip flexion (+) / extension', unit: 'angle (deg)' },
  { key: 'knee_flexion_deg', title: 'Knee flexion (+)', unit: 'angle (deg)' },
  { key: 'ankle_dorsiflexion_deg', title: 'Ankle dorsiflexion (+) / plantarflexion', unit: 'angle (deg)' },
  { key: 'pelvis_tilt_deg', data: 'pelvis_tilt_lab_deg', title: 'Pelvis tilt (+ posterior)', unit: 'angle (deg)' },
  { key: 'grf_vertical_bw', title: 'Vertical ground reaction force', unit: 'force (body weights)' },
];

const percent = Array.from({ length: 101 }, (_, i) => i);
const short = (v) => (Math.abs(v) >= 10 ? v.toFixed(0) : v.toFixed(1));

/**
 * One plot per compared signal in `container`: the human band (when `bands`), and each run's
 * best gait cycle of one leg (`side`), in its colour and dash (named by the page's legend).
 */
export async function renderCycleOverlay(container, runs, bands, side = 'right') {
  const P = plotly();
  const jobs = COMPARED_SIGNALS.map(async (sig) => {
    const div = gaitSlot(container, sig, 'compare', `${sig.title} over the gait cycle, the compared runs against the human reference`);
    const band = bandFor(bands, sig.key);
    const traces = bandTraces(band, band ? bands.source : '', true);
    const said = [];
    runs.forEach((r, i) => {
      const cycle = r.gait_cycle && r.gait_cycle.strides !== 0 ? r.gait_cycle[side] || {} : {};
      const s = (sig.data && cycle[sig.data]) || cycle[sig.key];
      if (!s || !Array.isArray(s.mean) || !s.mean.length) { said.push(`${runLabel(r.run)} no recorded stride`); return; }
      traces.push({
        type: 'scatter', mode: 'lines', x: percent.slice(0, s.mean.length), y: s.mean, name: runLabel(r.run),
        line: { color: runColor(i), width: 2, dash: runDash(i) },
        showlegend: false, // the section's legend names the runs (eight would fill the plot)
      });
      const e = extent(s.mean);
      said.push(`${runLabel(r.run)} from ${short(e.min)} to ${short(e.max)}`);
    });
    if (band) { const e = extent(band.mean); said.push(`human mean from ${short(e.min)} to ${short(e.max)}`); }
    div.dataset.runs = String(traces.filter((t) => t.legendgroup !== 'human').length);
    await P.react(div, traces, baseLayout({
      title: { text: sig.title, x: 0, xanchor: 'left', font: { size: 13 } },
      xaxis: axis('gait cycle (%)', { range: [0, 100], dtick: 20 }),
      yaxis: axis(sig.unit),
      margin: { l: 58, r: 10, t: 32, b: 40 },
      legend: { orientation: 'h', x: 0, y: -0.28, xanchor: 'left', yanchor: 'top', font: { size: 10 } },
      height: 300,
    }), CONFIG);
    const unit = sig.unit.replace(/^.*\((.*)\)$/, '$1');
    describe(div, `${sig.title}, ${side} leg (${unit}): ${said.join('; ')}.`, 'gait cycle (%)');
  });
  await Promise.all(jobs);
}
