// The library page (/library, /library?runs=3,5): cost of transport, stride length and stride
// frequency against speed for the shipped controllers (each at the speed its check rollout
// measured) and any runs' bests, over a person's relations with their sources. One answer of
// GET /api/speeds.
import { api } from '../api.js';
import { h, replace } from '../dom.js';
import * as fmt from '../format.js';
import { CONFIG, COLORS, axis, baseLayout, loadPlotly } from '../plots/common.js';
import { imageDownload } from '../plots/export.js';
import { runColor } from '../plots/compare.js';

// the library's points by model revision (≥ 3:1 against white), the runs' in their compare colours
const MODEL_COLORS = { 1: '#555555', 2: '#1d4e89', 3: '#137a5c' };
const HUMAN_FILL = { walk: 'rgba(110, 110, 110, 0.20)', run: 'rgba(194, 84, 0, 0.14)' };
const HUMAN_LINE = { walk: '#555555', run: '#9a4300' };
const GAIT_LABEL = { walk: 'walking', run: 'running' };

export const CHARTS = [
  { quantity: 'cost_of_transport', id: 'speed-cot', title: 'Cost of transport', unit: 'J/(kg·m)', digits: 1 },
  { quantity: 'stride_length_m', id: 'speed-stride', title: 'Stride length', unit: 'm', digits: 2 },
  { quantity: 'stride_frequency_hz', id: 'speed-frequency', title: 'Stride frequency', unit: 'Hz', digits: 2 },
];

/** The marker of a gait: its shape says walking (circle) or running (triangle), filled 3D, open planar. */
export function symbolOf(point) {
  const shape = point.gait === 'run' ? 'triangle-up' : 'circle';
  return point.planar ? `${shape}-open` : shape;
}

const dims = (p) => (p.planar ? 'planar' : '3D');
const pointLabel = (p) => (p.kind === 'run' ? (p.name.startsWith('#') ? p.name : `#${p.run_id} ${p.name}`) : p.name);

function hover(p) {
  return [
    `<b>${escapeText(pointLabel(p))}</b>`,
    `${GAIT_LABEL[p.gait] || p.gait}, ${dims(p)}, model revision ${p.model}${p.effort ? `, ${p.effort}` : ''}`,
    `speed ${fmt.withUnit(p.speed, 'm/s')} (target ${fmt.withUnit(p.target_speed, 'm/s')})`,
    `stride ${fmt.withUnit(p.stride_length_m, 'm')} at ${fmt.withUnit(p.stride_frequency_hz, 'Hz')} (${fmt.withUnit(p.cadence_steps_per_min, 'steps/min', 0)})`,
    `cost of transport ${fmt.withUnit(p.cost_of_transport, 'J/(kg·m)', 1)}`,
    p.kind === 'run' ? `from its ${p.source === 'recording' ? 'recording' : 'best'} of generation ${p.generation}` : 'from its check rollout',
  ].join('<br>');
}

// Plotly renders hover text as its own small HTML subset: the names are escaped for it
function escapeText(text) {
  return String(text).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');
}

function humanTraces(curves, quantity) {
  const traces = [];
  for (const c of curves.filter((x) => x.quantity === quantity)) {
    const name = `Person, ${GAIT_LABEL[c.gait]}`;
    traces.push(
      { x: c.speed, y: c.low, type: 'scatter', mode: 'lines', line: { width: 0 }, hoverinfo: 'skip', showlegend: false, legendgroup: name },
      {
        x: c.speed, y: c.high, type: 'scatter', mode: 'lines', fill: 'tonexty', fillcolor: HUMAN_FILL[c.gait], line: { width: 0 },
        hoverinfo: 'skip', showlegend: false, legendgroup: name,
      },
      {
        x: c.speed, y: c.mid, type: 'scatter', mode: 'lines', name, legendgroup: name, meta: { human: c.gait },
        line: { color: HUMAN_LINE[c.gait], dash: 'dash', width: 1.5 }, hovertemplate: `${name}: %{y:.2f} at %{x:.2f} m/s<extra></extra>`,
      },
    );
  }
  return traces;
}

function pointTraces(points, quantity) {
  const traces = [];
  const controllers = points.filter((p) => p.kind === 'controller' && p[quantity] !== null && p.speed !== null);
  const models = [...new Set(controllers.map((p) => p.model))].sort();
  for (const model of models) {
    const group = controllers.filter((p) => p.model === model);
    traces.push({
      x: group.map((p) => p.speed), y: group.map((p) => p[quantity]), type: 'scatter', mode: 'markers',
      name: `Library, model revision ${model}`, meta: { library: model },
      marker: { symbol: group.map(symbolOf), size: 10, color: MODEL_COLORS[model] || '#6a3d9a', line: { width: 1.5, color: MODEL_COLORS[model] || '#6a3d9a' } },
      text: group.map(hover), hovertemplate: '%{text}<extra></extra>',
    });
  }
  points.filter((p) => p.kind === 'run').forEach((p, i) => {
    if (p[quantity] === null || p.speed === null) return;
    traces.push({
      x: [p.speed], y: [p[quantity]], type: 'scatter', mode: 'markers', name: `${pointLabel(p)} (model revision ${p.model})`, meta: { run: p.run_id },
      marker: { symbol: [symbolOf(p)], size: 14, color: runColor(i), line: { width: 2, color: '#111111' } },
      text: [hover(p)], hovertemplate: '%{text}<extra></extra>',
    });
  });
  return traces;
}

function summaryOf(chart, points, curves) {
  const drawn = points.filter((p) => p[chart.quantity] !== null && p.speed !== null);
  const cites = curves.filter((c) => c.quantity === chart.quantity).map((c) => `${GAIT_LABEL[c.gait]}: ${c.citation}`);
  return `${chart.title} against speed for ${drawn.length} gait${drawn.length === 1 ? '' : 's'}, over a person's band (${cites.join('; ')}).`;
}

async function draw(div, chart, data) {
  const points = [...data.controllers, ...data.runs];
  const [mean, sd] = data.preferred_walking_speed;
  const layout = baseLayout({
    title: { text: `${chart.title} [${chart.unit}]`, font: { size: 14 } },
    hovermode: 'closest',
    xaxis: axis('speed [m/s]', { range: [0.6, 3.6] }),
    yaxis: axis(`${chart.title.toLowerCase()} [${chart.unit}]`, { rangemode: 'tozero' }),
    shapes: [{ type: 'rect', xref: 'x', yref: 'paper', x0: mean - sd, x1: mean + sd, y0: 0, y1: 1, fillcolor: 'rgba(29, 78, 137, 0.06)', line: { width: 0 }, layer: 'below' }],
    margin: { l: 60, r: 16, t: 40, b: 48 },
  });
  await window.Plotly.react(div, [...humanTraces(data.human, chart.quantity), ...pointTraces(points, chart.quantity)], layout, CONFIG);
}

function table(data) {
  const rows = [...data.controllers, ...data.runs];
  return h('table', { class: 'summary-table', id: 'speed-table' },
    h('caption', { text: 'Every gait drawn: the library\'s from their files\' check rollouts, the runs\' from their bests' }),
    h('thead', {}, h('tr', {}, ['Gait', 'Kind', 'Model revision', 'Speed', 'Stride length', 'Stride frequency', 'Cadence', 'Cost of transport', 'From']
      .map((t) => h('th', { scope: 'col', text: t })))),
    h('tbody', {}, rows.map((p) => h('tr', { dataset: { kind: p.kind, name: p.name } },
      h('th', { scope: 'row' }, p.kind === 'run' ? h('a', { href: `/runs/${p.run_id}`, 'data-nav': true, text: pointLabel(p) }) : p.name),
      h('td', { text: `${GAIT_LABEL[p.gait] || p.gait}, ${dims(p)}` }),
      h('td', { text: String(p.model) }),
      h('td', { text: fmt.withUnit(p.speed, 'm/s') }),
      h('td', { text: fmt.withUnit(p.stride_length_m, 'm') }),
      h('td', { text: fmt.withUnit(p.stride_frequency_hz, 'Hz') }),
      h('td', { text: fmt.withUnit(p.cadence_steps_per_min, 'steps/min', 0) }),
      h('td', { text: fmt.withUnit(p.cost_of_transport, 'J/(kg·m)', 1) }),
      h('td', { text: p.kind === 'run' ? `${p.source === 'recording' ? 'recording' : 'best'}${p.generation === null ? '' : ` of generation ${p.generation}`}` : 'check rollout' })))));
}

export async function libraryPage(main) {
  // the run ids of the address (`?runs=3,5`), as given: the API checks them
  const ids = (new URLSearchParams(window.location.search).get('runs') || '').trim();
  const data = await api.speeds(ids || undefined);
  const runs = data.runs;
  if (runs.length) document.title = `Library and ${runs.map((r) => `#${r.run_id}`).join(', ')} against speed · gaitlab`;
  const divs = CHARTS.map((c) => h('div', {
    class: 'plot speed-plot', id: c.id, role: 'img', dataset: { quantity: c.quantity },
    aria: { label: `${c.title} against speed`, describedby: `${c.id}-summary` },
  }));
  const summaries = CHARTS.map((c) => h('p', { class: 'muted small chart-summary', id: `${c.id}-summary`, text: summaryOf(c, [...data.controllers, ...runs], data.human) }));
  const [mean, sd] = data.preferred_walking_speed;
  replace(main,
    h('section', { class: 'page-head' }, h('h1', { text: 'The gait library against speed' })),
    h('section', { class: 'panel', 'aria-labelledby': 'speed-key-title' },
      h('h2', { id: 'speed-key-title', text: 'Reading the charts' }),
      h('p', { id: 'speed-key' },
        'Circles are walking gaits, triangles running ones; filled markers are 3D models, open ones planar. ',
        'The library\'s colour is its model revision; each run has its own colour with a dark outline',
        runs.length ? `: ${runs.map((r) => `#${r.run_id}`).join(', ')}.` : '. Tick runs in the runs list and choose Against speed to add them.'),
      h('p', { class: 'muted small', id: 'speed-human-note' },
        `The grey band is a person walking, the orange one running (dashed: the relation's middle); the shaded column is a person's preferred walking speed, ${mean} ± ${sd} m/s (${data.preferred_walking_speed_citation}). `,
        'The gaits\' cost of transport is the model\'s metabolic energy per kilogram and metre; a person\'s is gross (basal included).')),
    h('div', { class: 'page-tools' }, imageDownload(main, `library-against-speed${runs.length ? `-${runs.map((r) => r.run_id).join('-')}` : ''}.png`)),
    h('div', { class: 'speed-grid' }, CHARTS.map((c, i) => h('section', { class: 'panel', 'aria-labelledby': `${c.id}-title` },
      h('h2', { id: `${c.id}-title`, text: `${c.title} against speed` }), divs[i], summaries[i]))),
    h('section', { class: 'panel summary-panel', 'aria-labelledby': 'speed-table-title' },
      h('h2', { id: 'speed-table-title', text: 'The figures' }),
      h('div', { class: 'table-scroll', tabindex: '0', role: 'region', 'aria-label': 'Figures of every gait drawn' }, table(data))));
  await loadPlotly();
  for (const [i, chart] of CHARTS.entries()) await draw(divs[i], chart, data);
  return () => {
    if (window.Plotly) for (const div of main.querySelectorAll('.js-plotly-plot')) window.Plotly.purge(div);
  };
}
