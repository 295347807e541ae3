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

/**
 * metrics: the best's summary metrics (Result.metrics). gait: 'walk' | 'run'.
 * source: a line saying which evaluation these come from.
 */
export function renderSummary(container, metrics, { gait = 'walk', targetSpeed, source } = {}) {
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
