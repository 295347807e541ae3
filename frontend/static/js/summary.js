// The best gait's summary beside human figures (shared/reference/BENCHMARKS.md).
import { h, replace } from './dom.js';
import * as fmt from './format.js';

const HUMAN = {
  walk: {
    speed: ['1.24 ± 0.17 m/s preferred', 'Kowalsky et al. 2019'],
    stride_length: ['≈ 1.35–1.4 m at 1.25 m/s', 'Umberger & Martin 2007; Kowalsky et al. 2019'],
    stride_frequency: ['≈ 0.9 Hz at 1.3 m/s', 'Umberger & Martin 2007'],
    cot: ['3.0–3.5 J/(kg·m) gross at 1.25 m/s (≈ 2.1 net)', 'Roberts et al. 2016; Margaria et al. 1963'],
    grf: ['≈ 1.05 and 1.15 BW peaks, ≈ 0.8 BW trough', 'Bovi et al. 2011'],
  },
  run: {
    speed: ['walk–run transition ≈ 2 m/s', ''],
    stride_length: ['–', ''],
    stride_frequency: ['–', ''],
    cot: ['≈ 4.2 J/(kg·m) net, nearly independent of speed', 'Margaria et al. 1963'],
    grf: ['≈ 2.2–2.6 BW peak at 3 m/s', 'Keller et al. 1996'],
  },
};

const pct = (x) => (x === null || x === undefined ? '–' : `${Math.round(100 * x)} %`);

/** Rows of the recording's human-likeness figures (Result.human; docs/model.md). */
function humanRows(hl, gait) {
  if (!hl) return [];
  const cov = hl.band_coverage || {};
  const rows = [
    ['Human-likeness', hl.score === undefined ? '–' : `${Math.round(hl.score)} / 100`, 'score, docs/model.md', ['100', '']],
  ];
  if (gait !== 'run') {
    rows.push(['Inside the human band', `hip ${pct(cov.hip)}, knee ${pct(cov.knee)}, ankle ${pct(cov.ankle)}`, 'of the gait cycle', ['≥ 70 % at 1.25 m/s', 'Bovi et al. 2011']]);
  }
  rows.push(
    ['Cadence', fmt.withUnit(hl.cadence_steps_per_min, 'steps/min', 0), '', gait === 'run' ? ['≈ 170 at 3 m/s', ''] : ['≈ 100–120 at 1.25 m/s', 'Umberger & Martin 2007']],
    ['Stance knee', `min ${fmt.withUnit(hl.stance_knee_flexion_min_deg, '°', 1)}, peak ${fmt.withUnit(hl.stance_knee_flexion_peak_deg, '°', 1)}`, 'flexion', gait === 'run' ? ['peak ≈ 30–50°', ''] : ['never below −2°, loading peak 10–25°', 'Bovi et al. 2011']],
    ['Peak vertical GRF, 15 Hz', fmt.withUnit(hl.peak_grf_filtered_bw, 'BW'), `${fmt.withUnit(hl.peak_grf_raw_bw, 'BW')} unfiltered`, gait === 'run' ? ['≈ 2.2–2.6 BW at 3 m/s', 'Keller et al. 1996'] : ['≈ 1.1–1.2 BW', 'Bovi et al. 2011']],
    ['COM vertical excursion', hl.com_vertical_excursion_m === null || hl.com_vertical_excursion_m === undefined ? '–' : fmt.withUnit(100 * hl.com_vertical_excursion_m, 'cm', 1), '', gait === 'run' ? ['≈ 6–10 cm', ''] : ['≈ 3–6 cm', '']],
  );
  return rows;
}

/**
 * metrics: the best's summary metrics (Result.metrics). gait: 'walk' | 'run'.
 * source: a line saying which evaluation these come from. human: the recording's
 * human-likeness figures (Result.human), when a recording exists.
 */
export function renderSummary(container, metrics, { gait = 'walk', targetSpeed, source, human: hl } = {}) {
  const human = HUMAN[gait] || HUMAN.walk;
  if (!metrics) {
    replace(container, h('p', { class: 'muted', text: 'No generation has been evaluated yet.' }));
    return;
  }
  const rows = [
    ['Speed', fmt.withUnit(metrics.mean_speed, 'm/s'), `target ${fmt.withUnit(targetSpeed, 'm/s')}`, human.speed],
    ['Stride length', fmt.withUnit(metrics.stride_length_m, 'm'), '', human.stride_length],
    ['Stride frequency', fmt.withUnit(metrics.stride_frequency_hz, 'Hz'), '', human.stride_frequency],
    ['Cost of transport', fmt.withUnit(metrics.cost_of_transport, 'J/(kg·m)'), 'gross (basal included)', human.cot],
    ['Peak vertical GRF', fmt.withUnit(metrics.peak_grf_bw, 'BW'), '', human.grf],
    ['Distance', fmt.withUnit(metrics.distance_m, 'm'), `in ${fmt.withUnit(metrics.duration_s, 's', 1)}`, ['', '']],
    ['Steps', metrics.steps ?? '–', '', ['', '']],
    ['Fall', metrics.fall_time === null || metrics.fall_time === undefined ? 'none' : `at ${fmt.withUnit(metrics.fall_time, 's')}`, '', ['', '']],
  ];
  if (gait === 'run' && metrics.flight_fraction !== undefined && metrics.flight_fraction !== null) {
    rows.push(['Flight phase', pct(metrics.flight_fraction), 'of strides', ['every stride', '']]);
  }
  rows.push(...humanRows(hl, gait));
  replace(container,
    h('table', { class: 'summary-table' },
      h('caption', { text: source || 'Best gait' }),
      h('thead', {}, h('tr', {},
        h('th', { scope: 'col', text: 'Quantity' }),
        h('th', { scope: 'col', text: 'Simulation' }),
        h('th', { scope: 'col', text: gait === 'run' ? 'Human running' : 'Human walking' }))),
      h('tbody', {}, rows.map(([label, value, note, [humanValue, cite]]) => h('tr', { dataset: { quantity: label } },
        h('th', { scope: 'row', text: label }),
        h('td', {}, h('span', { class: 'value', text: String(value) }), note ? h('span', { class: 'muted small note', text: ` ${note}` }) : null),
        h('td', {}, humanValue || '–', cite ? h('span', { class: 'muted small cite', text: ` (${cite})` }) : null))))));
}
