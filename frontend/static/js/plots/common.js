// Shared Plotly settings. Plotly is plotly.js's partial "basic" bundle (scatter and bar, the
// trace types drawn here), vendored at /static/vendor/plotly-basic.min.js and loaded by the
// pages with charts only (loadPlotly).

// Every line colour has ≥ 3:1 contrast against the white background; left and right legs also
// differ by dash style (SIDE_DASH), not by colour only.
export const COLORS = {
  best: '#1d4e89',
  median: '#4a7fc1',
  worst: '#b8433a',
  runBest: '#111111',
  sigma: '#6a3d9a',
  right: '#c25400',
  left: '#137a5c',
  human: 'rgba(110, 110, 110, 0.22)',
  humanLine: '#555555',
  terms: ['#8c564b', '#b8237f', '#666666', '#6f7000', '#00778a', '#7b4fa8', '#2a7d2a', '#b35900'],
};
export const SIDE_DASH = { right: 'solid', left: 'dot' };
export const SIDE_PATTERN = { right: '', left: '/' };

export const PLOTLY_URL = '/static/vendor/plotly-basic.min.js';

let loading = null;
/** Loads Plotly once (a classic script: the bundle sets window.Plotly). */
export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const s = document.createElement('script');
      s.src = PLOTLY_URL;
      s.onload = () => resolve(window.Plotly);
      s.onerror = () => { loading = null; reject(new Error(`Plotly did not load (${PLOTLY_URL}).`)); };
      document.head.append(s);
    });
  }
  return loading;
}

export function plotly() {
  if (!window.Plotly) throw new Error(`Plotly did not load (${PLOTLY_URL}).`);
  return window.Plotly;
}

// No mode bar (its buttons are dozens of tab stops, one of them sends the chart to a third-party
// site): the run page offers one image download of its charts instead.
export const CONFIG = {
  responsive: true,
  displaylogo: false,
  displayModeBar: false,
};

export function baseLayout(extra = {}) {
  return {
    font: { family: 'system-ui, -apple-system, "Segoe UI", Roboto, sans-serif', size: 12, color: '#222' },
    margin: { l: 60, r: 16, t: 36, b: 48 },
    paper_bgcolor: '#fff',
    plot_bgcolor: '#fff',
    hovermode: 'x unified',
    legend: { orientation: 'h', x: 0, y: -0.22, xanchor: 'left', yanchor: 'top', font: { size: 11 } },
    ...extra,
  };
}

export function axis(title, extra = {}) {
  return {
    title: { text: title, standoff: 6 },
    gridcolor: '#e6e6e6',
    zerolinecolor: '#bbb',
    linecolor: '#888',
    ticks: 'outside',
    automargin: true,
    ...extra,
  };
}

/** Values for a log axis: non-positive and non-finite values become gaps. */
export function positive(v) {
  return typeof v === 'number' && Number.isFinite(v) && v > 0 ? v : null;
}

/** A generation axis: whole-number ticks (a short run would show 0.5, 1.5). */
export function generationAxis(count, extra = {}) {
  const ticks = count <= 10 ? { tick0: 0, dtick: 1 } : {};
  return axis('generation', { rangemode: 'tozero', tickformat: 'd', ...ticks, ...extra });
}

function cellText(v) {
  if (v === null || v === undefined || (typeof v === 'number' && !Number.isFinite(v))) return '–';
  if (typeof v === 'number') return Number.isInteger(v) ? String(v) : Number(v.toPrecision(4)).toString();
  return String(v);
}

/** The drawn traces of a chart as a table: one column per trace, one row per x value. */
export function dataTable(div, xLabel) {
  const traces = (div.data || []).filter((t) => t.name && Array.isArray(t.y) && t.hoverinfo !== 'skip');
  const table = document.createElement('table');
  const head = table.createTHead().insertRow();
  for (const text of [xLabel, ...traces.map((t) => t.name)]) {
    const th = document.createElement('th');
    th.scope = 'col';
    th.textContent = text;
    head.append(th);
  }
  const xs = [];
  const seen = new Set();
  for (const t of traces) for (const x of t.x || []) if (!seen.has(x)) { seen.add(x); xs.push(x); }
  const columns = traces.map((t) => new Map((t.x || []).map((x, i) => [x, t.y[i]])));
  const body = table.createTBody();
  for (const x of xs) {
    const row = body.insertRow();
    const th = document.createElement('th');
    th.scope = 'row';
    th.textContent = cellText(x);
    row.append(th);
    for (const col of columns) row.insertCell().textContent = cellText(col.get(x));
  }
  return table;
}

/**
 * A chart's text, after its div: a one-line summary (also the chart's accessible description)
 * and its data as a table on demand (built when opened, from what is drawn then).
 */
export function describe(div, summary, xLabel) {
  const id = `${div.id || `chart-${div.dataset.signal || 'x'}`}-text`;
  let box = document.getElementById(id);
  if (!box) {
    box = document.createElement('div');
    box.className = 'chart-text';
    box.id = id;
    const p = document.createElement('p');
    p.className = 'chart-summary';
    p.id = `${id}-summary`;
    const details = document.createElement('details');
    details.className = 'chart-data';
    const sum = document.createElement('summary');
    sum.textContent = 'Data table';
    const scroll = document.createElement('div');
    scroll.className = 'table-scroll';
    scroll.tabIndex = 0;
    scroll.setAttribute('role', 'region');
    details.append(sum, scroll);
    details.addEventListener('toggle', () => {
      if (details.open) scroll.replaceChildren(dataTable(div, box.dataset.xLabel || 'x'));
    });
    box.append(p, details);
    div.after(box);
    div.setAttribute('aria-describedby', p.id);
  }
  box.dataset.xLabel = xLabel;
  const label = div.getAttribute('aria-label') || 'chart';
  box.querySelector('.table-scroll').setAttribute('aria-label', `Data of: ${label}`);
  box.querySelector('.chart-summary').textContent = summary;
  const details = box.querySelector('details');
  if (details.open) box.querySelector('.table-scroll').replaceChildren(dataTable(div, xLabel));
}

/** "from A to B" of a series' finite values, or null. */
export function extent(values) {
  const v = (values || []).filter((x) => typeof x === 'number' && Number.isFinite(x));
  if (!v.length) return null;
  return { min: Math.min(...v), max: Math.max(...v), first: v[0], last: v[v.length - 1] };
}

/**
 * A horizontal legend under the plot area, clear of the x axis's tick labels and title (a
 * fraction of the plot area would be too close on a short plot or a phone).
 */
export function legendBelow(el, height, margin, extra = {}) {
  const h = (el && el.clientHeight) || height;
  const area = Math.max(80, h - margin.t - margin.b);
  return { orientation: 'h', x: 0, y: -100 / area, xanchor: 'left', yanchor: 'top', font: { size: 11 }, ...extra };
}
