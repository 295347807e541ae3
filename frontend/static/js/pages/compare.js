// The compare page (/compare?runs=3,5,9): the runs' cost curves overlaid, their best gait
// cycles over the human bands, their best gaits' figures side by side, the configuration
// fields that differ, and the best gaits' replays synchronized by gait cycle. Its data is one
// answer of GET /api/compare; the replays read each run's recording and model after it.
import { api, normalizeRun } from '../api.js';
import { bandsFromApi } from '../bands.js';
import { h, replace } from '../dom.js';
import * as fmt from '../format.js';
import { stateBadge } from '../badge.js';
import { loadPlotly } from '../plots/common.js';
import { imageDownload } from '../plots/export.js';
import {
  RUN_DASHES, TERM_LABELS, renderCostOverlay, renderCycleOverlay, renderSigmaOverlay, runColor, runDash, runLabel, termsOf,
} from '../plots/compare.js';
import { Replay3D } from '../replay3d.js';
import { SyncReplays } from '../sync-replay.js';

const SVG = 'http://www.w3.org/2000/svg';
// Plotly's dash names as SVG dash arrays, for the legend's line samples
const DASH_ARRAY = {
  solid: '', dash: '9 4', dot: '2 3', dashdot: '9 3 2 3', longdash: '15 4', longdashdot: '15 3 2 3',
};

/** A short line in the run's colour and dash, as the charts draw it (decorative). */
export function swatch(i) {
  const svg = document.createElementNS(SVG, 'svg');
  svg.setAttribute('class', 'run-swatch');
  svg.setAttribute('width', '36');
  svg.setAttribute('height', '10');
  svg.setAttribute('aria-hidden', 'true');
  svg.setAttribute('focusable', 'false');
  const line = document.createElementNS(SVG, 'line');
  for (const [k, v] of Object.entries({ x1: '1', y1: '5', x2: '35', y2: '5', 'stroke-width': '3', stroke: runColor(i) })) line.setAttribute(k, v);
  const dash = runDash(i);
  const array = DASH_ARRAY[dash] ?? dash.replace(/px/g, '').replace(/,/g, ' ');
  if (array) line.setAttribute('stroke-dasharray', array);
  svg.append(line);
  return svg;
}

/** The run ids of the address (`?runs=3,5,9`), as given: the API checks them. */
export function runIdsOf(search) {
  return (new URLSearchParams(search).get('runs') || '').trim();
}

let bandsCache = null;

const pct = (x) => (x === null || x === undefined ? '–' : `${Math.round(100 * x)} %`);
const human = (r) => r.summary.human || {};

// the summary's rows: label, cell of one compared run
const ROWS = [
  ['Figures from', (r) => (r.summary.source === 'none' ? 'no generation yet'
    : `${r.summary.source === 'recording' ? 'recording' : 'best'} of generation ${r.summary.generation}`)],
  ['Best cost', (r) => fmt.cost(r.run.best_cost)],
  ['Speed', (r) => `${fmt.withUnit(r.summary.mean_speed, 'm/s')} (target ${fmt.withUnit(r.run.sim.target_speed, 'm/s')})`],
  ['Stride length', (r) => fmt.withUnit(r.summary.stride_length_m, 'm')],
  ['Stride frequency', (r) => fmt.withUnit(r.summary.stride_frequency_hz, 'Hz')],
  ['Cost of transport', (r) => fmt.withUnit(r.summary.cost_of_transport, 'J/(kg·m)')],
  ['Peak vertical GRF', (r) => fmt.withUnit(r.summary.peak_grf_bw, 'BW')],
  ['Fall', (r) => (r.summary.source === 'none' ? '–' : r.summary.fall_time === null ? 'none' : `at ${fmt.withUnit(r.summary.fall_time, 's')}`)],
  ['Human-likeness', (r) => (human(r).score === undefined || human(r).score === null ? '–' : `${Math.round(human(r).score)} / 100`)],
  ['Inside the human band', (r) => {
    const c = human(r).band_coverage;
    return c ? `hip ${pct(c.hip)}, knee ${pct(c.knee)}, ankle ${pct(c.ankle)}` : '–';
  }],
  ['Cadence', (r) => fmt.withUnit(human(r).cadence_steps_per_min, 'steps/min', 0)],
  ['Stance knee', (r) => (human(r).stance_knee_flexion_peak_deg === undefined ? '–'
    : `min ${fmt.withUnit(human(r).stance_knee_flexion_min_deg, '°', 1)}, peak ${fmt.withUnit(human(r).stance_knee_flexion_peak_deg, '°', 1)}`)],
  ['Peak vertical GRF, 15 Hz', (r) => fmt.withUnit(human(r).peak_grf_filtered_bw, 'BW')],
  ['COM vertical excursion', (r) => (typeof human(r).com_vertical_excursion_m === 'number' ? fmt.withUnit(100 * human(r).com_vertical_excursion_m, 'cm', 1) : '–')],
  ['Generations', (r) => String(r.summary.generations)],
  ['Evaluations', (r) => String(r.summary.evaluations)],
  ['Wall time', (r) => fmt.duration(r.summary.wall_time_s)],
];

function valueText(v) {
  if (v === null || v === undefined) return '–';
  if (typeof v === 'string') return v;
  if (typeof v === 'number') return Number.isInteger(v) ? String(v) : String(Number(v.toPrecision(6)));
  return JSON.stringify(v);
}

function runHeader(r, i) {
  return h('th', { scope: 'col', dataset: { run: String(r.run.id) } }, swatch(i),
    h('a', { href: `/runs/${r.run.id}`, text: runLabel(r.run) }));
}

export async function comparePage(main) {
  const ids = runIdsOf(window.location.search);
  const data = await api.compare(ids);
  const runs = data.runs;
  document.title = `Compare ${runs.map((r) => `#${r.run.id}`).join(', ')} · gaitlab`;

  // ---- legend: which colour and dash is which run ----------------------------------------
  const legend = h('ul', { class: 'compare-legend', id: 'compare-legend', 'aria-label': 'Compared runs' },
    runs.map((r, i) => {
      const run = normalizeRun(r.run);
      return h('li', { dataset: { run: String(run.id), dash: RUN_DASHES[i % RUN_DASHES.length] } }, swatch(i),
        h('a', { href: `/runs/${run.id}`, text: runLabel(r.run) }), ' ', stateBadge(run.state),
        h('span', { class: 'muted small', text: ` ${run.preset}, ${fmt.EFFORT_LABELS[run.effort] || run.effort}, ${fmt.OBJECTIVE_LABELS[run.objective] || run.objective}` }));
    }));
  // the same key over the gait cycle plots, which draw no legend of their own for the runs
  const cycleLegend = h('ul', { class: 'compare-legend', id: 'compare-cycle-legend', 'aria-label': 'Line of each run on the gait cycle plots' },
    runs.map((r, i) => h('li', { dataset: { run: String(r.run.id) } }, swatch(i), h('span', { text: runLabel(r.run) }))));

  // ---- the sections ------------------------------------------------------------------------
  const terms = termsOf(runs);
  const termSelect = h('select', { id: 'compare-term' },
    h('option', { value: '', text: 'Best cost (all terms)' }),
    terms.map((t) => h('option', { value: t, text: `Term: ${TERM_LABELS[t] || t}` })));
  const costDiv = h('div', { class: 'plot cost-plot', id: 'compare-cost', role: 'img', aria: { label: 'Cost per generation of the compared runs, log scale' } });
  const sigmaDiv = h('div', { class: 'plot sigma-plot', id: 'compare-sigma', role: 'img', aria: { label: 'CMA-ES step size per generation of the compared runs' } });
  const historyNote = h('p', { class: 'muted small', id: 'compare-history-note' });
  const sideSelect = h('select', { id: 'compare-side' },
    h('option', { value: 'right', text: 'Right leg' }), h('option', { value: 'left', text: 'Left leg' }));
  const cycleGrid = h('div', { class: 'gait-grid', id: 'compare-cycles' });
  const cycleNote = h('p', { class: 'muted small', id: 'compare-cycle-note' });
  const replayBox = h('div', { id: 'compare-replay-box' });
  const replayNote = h('p', { class: 'muted small', id: 'compare-replay-note', text: 'Reading the recordings…' });
  const overlayBtn = h('button', { type: 'button', class: 'btn', id: 'compare-3d-show', hidden: true, text: 'Overlay the first two in 3D' });
  const overlayBox = h('div', { class: 'replay replay3d compare-overlay', id: 'compare-3d', hidden: true });

  const summaryTable = h('table', { class: 'summary-table compare-table', id: 'compare-summary' },
    h('caption', { text: 'The best gait of each run: from its latest recording, else from its best generation' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', text: 'Quantity' }), runs.map(runHeader))),
    h('tbody', {}, ROWS.map(([label, cell]) => h('tr', { dataset: { quantity: label } },
      h('th', { scope: 'row', text: label }),
      runs.map((r) => h('td', { text: cell(r) }))))));

  const diff = data.differences;
  const diffBody = diff.length
    ? h('table', { class: 'summary-table compare-table', id: 'compare-diff' },
      h('caption', { text: `${diff.length} configuration field${diff.length === 1 ? ' differs' : 's differ'}; the others are the same in every run` }),
      h('thead', {}, h('tr', {}, h('th', { scope: 'col', text: 'Field' }), runs.map(runHeader))),
      h('tbody', {}, diff.map((d) => h('tr', { dataset: { field: d.field } },
        h('th', { scope: 'row' }, h('code', { text: d.field })),
        d.values.map((v) => h('td', { text: valueText(v) }))))))
    : h('p', { id: 'compare-diff', class: 'muted', text: 'No configuration field differs: the runs are configured alike.' });

  replace(main,
    h('section', { class: 'page-head' }, h('h1', { text: `Compare ${runs.length} runs` }),
      h('div', { class: 'page-actions' }, h('a', { class: 'btn', id: 'compare-speeds', href: `/library?runs=${runs.map((r) => r.run.id).join(',')}`, 'data-nav': true, text: 'Against speed, with the library' }))),
    h('section', { class: 'panel', 'aria-labelledby': 'compare-runs-title' },
      h('h2', { id: 'compare-runs-title', text: 'Runs' }), legend,
      h('p', { class: 'muted small', text: 'Each run keeps its colour and its dash style on every chart.' })),
    h('div', { class: 'page-tools' }, imageDownload(main, `compare-${runs.map((r) => r.run.id).join('-')}-charts.png`)),
    h('section', { class: 'panel cost-panel', 'aria-labelledby': 'compare-cost-title' },
      h('h2', { id: 'compare-cost-title', text: 'Optimization' }),
      h('div', { class: 'field inline' }, h('label', { for: 'compare-term', text: 'Cost' }), termSelect),
      costDiv, sigmaDiv, historyNote),
    h('section', { class: 'panel', 'aria-labelledby': 'compare-cycle-title' },
      h('h2', { id: 'compare-cycle-title', text: 'Best gaits over the gait cycle' }),
      h('div', { class: 'field inline' }, h('label', { for: 'compare-side', text: 'Leg' }), sideSelect),
      cycleNote, cycleLegend, cycleGrid),
    h('section', { class: 'panel summary-panel', 'aria-labelledby': 'compare-summary-title' },
      h('h2', { id: 'compare-summary-title', text: 'Summary of the best gaits' }),
      h('div', { class: 'table-scroll', tabindex: '0', role: 'region', 'aria-label': 'Summary of the best gaits' }, summaryTable)),
    h('section', { class: 'panel', 'aria-labelledby': 'compare-diff-title' },
      h('h2', { id: 'compare-diff-title', text: 'Configuration: what differs' }),
      h('div', { class: 'table-scroll', tabindex: '0', role: 'region', 'aria-label': 'Configuration fields that differ' }, diffBody)),
    h('section', { class: 'panel replay-panel', 'aria-labelledby': 'compare-replay-title' },
      h('h2', { id: 'compare-replay-title', text: 'Replays of the best gaits, synchronized by gait cycle' }),
      replayNote, replayBox, overlayBtn, overlayBox));

  // ---- charts --------------------------------------------------------------------------------
  await loadPlotly();
  if (!bandsCache) bandsCache = api.bands().then(bandsFromApi).catch(() => null);
  const bands = await bandsCache;
  const walking = runs.every((r) => r.run.sim.gait === 'walk');
  const drawCycles = () => renderCycleOverlay(cycleGrid, runs, walking ? bands : null, sideSelect.value);
  await renderCostOverlay(costDiv, runs, null);
  await renderSigmaOverlay(sigmaDiv, runs);
  historyNote.textContent = runs.map((r) => `${runLabel(r.run)}: ${r.history.total} generation${r.history.total === 1 ? '' : 's'}${r.history.downsampled ? ` (${r.history.items.length} drawn)` : ''}`).join('; ');
  await drawCycles();
  const unrecorded = runs.filter((r) => !r.gait_cycle).map((r) => runLabel(r.run));
  cycleNote.textContent = [
    `Each run's best: the mean over the complete strides of its latest recording${walking && bands ? `, against ${bands.source}` : ''}.`,
    walking ? '' : 'No human band for running is shipped: the gaits are drawn alone.',
    unrecorded.length ? `Not recorded yet: ${unrecorded.join(', ')}.` : '',
  ].filter(Boolean).join(' ');
  termSelect.addEventListener('change', () => renderCostOverlay(costDiv, runs, termSelect.value || null));
  sideSelect.addEventListener('change', () => drawCycles());

  // ---- replays -------------------------------------------------------------------------------
  const replays = new SyncReplays(replayBox);
  let overlay = null;
  let disposed = false;
  (async () => {
    const items = await Promise.all(runs.map(async (r, i) => {
      if (!r.gait_cycle) return null;
      const [recording, modelXml] = await Promise.all([
        api.recording(r.run.id, String(r.gait_cycle.generation)).catch(() => null),
        r.run.has_model ? api.model(r.run.id).catch(() => null) : Promise.resolve(null),
      ]);
      return recording ? { id: r.run.id, label: runLabel(r.run), swatch: swatch(i), recording, modelXml } : null;
    }));
    if (disposed) return;
    const shown = items.filter(Boolean);
    replays.load(shown);
    if (shown.length >= 2) {
      overlayBtn.hidden = false;
      overlayBtn.addEventListener('click', async () => {
        overlayBtn.hidden = true;
        overlayBox.hidden = false;
        const [a, b] = shown;
        overlay = new Replay3D(overlayBox, { controls: false, idPrefix: 'compare-3d', label: `3D overlay of ${a.label} (solid) and ${b.label} (ghosted)` });
        try {
          await overlay.load([a, b].map((x) => ({ trajectories: x.recording.trajectories, modelXml: x.modelXml, label: x.label, world: x.recording.world })));
        } catch (err) { overlay.note.textContent = err.message; return; }
        replays.onDraw = (times) => overlay.setTimes(times.slice(0, 2));
        replays.draw();
      }, { once: true });
    }
    const missing = runs.length - shown.length;
    replayNote.textContent = shown.length
      ? `The best gait of ${shown.length} run${shown.length === 1 ? '' : 's'}${missing ? `; ${missing} without a recording yet` : ''}. One clock in strides drives them all.`
      : 'No compared run has a recording of its best gait yet.';
  })().catch((err) => { replayNote.textContent = `Could not read the recordings: ${err.message}`; });

  return () => {
    disposed = true;
    replays.destroy();
    if (overlay) overlay.destroy();
    if (window.Plotly) for (const div of main.querySelectorAll('.js-plotly-plot')) window.Plotly.purge(div);
  };
}
