// A warm-started run against the gait it started from (GET /api/runs/{id}/source/recording):
// the best's figures and human-likeness beside the source's, and the change. The gait cycle
// panel overlays the source's curves.
import { h, replace } from '../dom.js';
import * as fmt from '../format.js';

/** The source's name as the page says it: a library controller, or another run. */
export function sourceName(document) {
  const source = (document && document.source) || {};
  if (source.controller) return `${source.controller} (gait library)`;
  if (source.run_id) return `run #${source.run_id}`;
  return 'the source';
}

const pct = (x) => (x === null || x === undefined ? null : 100 * x);

// [label, unit, digits, value of a recording document]
const ROWS = [
  ['Simulated', 's', 1, (d) => d.metrics?.duration_s],
  ['Speed', 'm/s', 2, (d) => d.metrics?.mean_speed],
  ['Stride length', 'm', 2, (d) => d.metrics?.stride_length_m],
  ['Stride frequency', 'Hz', 2, (d) => d.metrics?.stride_frequency_hz],
  ['Cost of transport', 'J/(kg·m)', 2, (d) => d.metrics?.cost_of_transport],
  ['Peak vertical GRF', 'BW', 2, (d) => d.metrics?.peak_grf_bw],
  ['Human-likeness', '/ 100', 0, (d) => d.human?.score],
  ['Hip inside the human band', '%', 0, (d) => pct(d.human?.band_coverage?.hip)],
  ['Knee inside the human band', '%', 0, (d) => pct(d.human?.band_coverage?.knee)],
  ['Ankle inside the human band', '%', 0, (d) => pct(d.human?.band_coverage?.ankle)],
  ['Cadence', 'steps/min', 0, (d) => d.human?.cadence_steps_per_min],
  ['Stance knee, minimum', '°', 1, (d) => d.human?.stance_knee_flexion_min_deg],
  ['Stance knee, peak', '°', 1, (d) => d.human?.stance_knee_flexion_peak_deg],
  ['Peak vertical GRF, 15 Hz', 'BW', 2, (d) => d.human?.peak_grf_filtered_bw],
  ['COM vertical excursion', 'cm', 1, (d) => (d.human?.com_vertical_excursion_m == null ? null : 100 * d.human.com_vertical_excursion_m)],
];

export function sourcePanel() {
  const box = h('div', { id: 'source-compare' });
  const element = h('section', { class: 'panel source-panel', 'aria-labelledby': 'source-title', hidden: true },
    h('h2', { id: 'source-title', text: 'Against the gait it started from' }), box);

  return {
    element,
    /** The run's shown recording against its source's (either may be missing). */
    show(recording, source) {
      element.hidden = !source;
      if (!source) return;
      const name = sourceName(source);
      if (!recording) {
        replace(box, h('p', { class: 'muted', text: `Started from ${name}; its best is compared with it once recorded.` }));
        return;
      }
      const number = (v, unit, digits) => (v === null || v === undefined || !Number.isFinite(Number(v)) ? '–' : fmt.withUnit(v, unit, digits));
      const change = (a, b, unit, digits) => {
        if (![a, b].every((v) => v !== null && v !== undefined && Number.isFinite(Number(v)))) return '–';
        const d = Number(a) - Number(b);
        const rel = Number(b) !== 0 ? ` (${d >= 0 ? '+' : ''}${Math.round((100 * d) / Math.abs(Number(b)))} %)` : '';
        return `${d >= 0 ? '+' : '−'}${fmt.num(Math.abs(d), digits)} ${unit}${unit === '%' ? ' points' : ''}${unit === '%' ? '' : rel}`;
      };
      const fall = (d) => (d.metrics?.fall_time === null || d.metrics?.fall_time === undefined ? 'none' : `at ${fmt.withUnit(d.metrics.fall_time, 's')}`);
      const rows = ROWS.map(([label, unit, digits, get]) => [label, number(get(recording), unit, digits), number(get(source), unit, digits), change(get(recording), get(source), unit, digits)]);
      rows.push(['Fall', fall(recording), fall(source), '']);
      replace(box,
        h('table', { class: 'summary-table source-table' },
          h('caption', { text: `Best of generation ${recording.generation} against ${name}` }),
          h('thead', {}, h('tr', {},
            h('th', { scope: 'col', text: 'Quantity' }),
            h('th', { scope: 'col', text: 'This run' }),
            h('th', { scope: 'col', text: name }),
            h('th', { scope: 'col', text: 'Change' }))),
          h('tbody', {}, rows.map(([label, mine, theirs, diff]) => h('tr', { dataset: { quantity: label } },
            h('th', { scope: 'row', text: label }),
            h('td', { class: 'value', text: mine }),
            h('td', { class: 'source-value', text: theirs }),
            h('td', { class: 'change', text: diff }))))));
    },
  };
}
