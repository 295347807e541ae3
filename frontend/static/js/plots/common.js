// Shared Plotly settings. Plotly is the bundle served at /static/vendor/plotly.min.js.

export const COLORS = {
  best: '#1d4e89',
  median: '#5b8fd1',
  worst: '#b8433a',
  runBest: '#111111',
  sigma: '#6a3d9a',
  right: '#d95f02',
  left: '#1b9e77',
  human: 'rgba(110, 110, 110, 0.22)',
  humanLine: '#555555',
  terms: ['#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf', '#9467bd', '#2ca02c', '#ff7f0e'],
};

export function plotly() {
  if (!window.Plotly) throw new Error('Plotly did not load (/static/vendor/plotly.min.js).');
  return window.Plotly;
}

export const CONFIG = {
  responsive: true,
  displaylogo: false,
  modeBarButtonsToRemove: ['lasso2d', 'select2d', 'autoScale2d', 'toggleSpikelines'],
  toImageButtonOptions: { format: 'png', scale: 2 },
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
