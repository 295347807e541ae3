// Cost per generation (best, median, worst, the best's terms; log scale) and CMA-ES step size.
// Live generations are appended with Plotly.extendTraces; a long history is re-read downsampled.
// A staged run's stage boundaries are vertical lines with the stage's name (setStages).
import { COLORS, CONFIG, axis, baseLayout, describe, extent, generationAxis, legendBelow, plotly, positive } from './common.js';
import { cost as fmtCost } from '../format.js';

export const TERM_ORDER = ['effort', 'fall', 'vel', 'head', 'headv', 'torso', 'foot', 'flight'];
export const TERM_LABELS = {
  effort: 'effort', fall: 'fall', vel: 'velocity', head: 'head orientation', headv: 'head velocity',
  torso: 'torso orientation', foot: 'foot contact', flight: 'steps without flight',
};
const BASE = [
  { key: 'best', name: 'best', color: COLORS.best, width: 2.2 },
  { key: 'median', name: 'median', color: COLORS.median, width: 1.4 },
  { key: 'worst', name: 'worst', color: COLORS.worst, width: 1.2 },
];

export class CostPlots {
  constructor(costEl, sigmaEl) {
    this.costEl = costEl;
    this.sigmaEl = sigmaEl;
    this.terms = [];
    this.points = 0;
    this.stages = [];
  }

  /** The run's stages ({index, name, firstGeneration}): a line and a label where each began. */
  async setStages(stages) {
    this.stages = stages || [];
    if (!this.points) return;
    await plotly().relayout(this.costEl, stageMarks(this.stages));
  }

  /** Draws from scratch from a list of normalized generations. */
  async render(gens) {
    const P = plotly();
    this.terms = termsOf(gens);
    const x = gens.map((g) => g.index);
    const traces = BASE.map((b) => ({
      type: 'scatter', mode: 'lines', name: b.name, x, y: gens.map((g) => positive(g[b.key])),
      line: { color: b.color, width: b.width },
    }));
    this.terms.forEach((t, i) => traces.push({
      type: 'scatter', mode: 'lines', name: `best: ${TERM_LABELS[t] || t}`, x,
      y: gens.map((g) => positive(g.breakdown[t])),
      line: { color: COLORS.terms[i % COLORS.terms.length], width: 1.2, dash: 'dot' },
    }));
    const narrow = (this.costEl.clientWidth || 800) < 560;
    const layout = baseLayout({
      title: { text: 'Cost per generation', x: 0, xanchor: 'left', font: { size: 14 } },
      xaxis: generationAxis(gens.length),
      yaxis: axis('cost (log scale)', { type: 'log', exponentformat: 'power' }),
      legend: legendBelow(this.costEl, 380, { t: 36, b: 48 }, {
        traceorder: 'normal', font: { size: narrow ? 10 : 11 }, entrywidthmode: 'fraction', entrywidth: narrow ? 0.5 : 0.25,
      }),
      margin: { l: 60, r: 16, t: 36, b: 48 },
      uirevision: 'cost',
      ...stageMarks(this.stages),
    });
    await P.react(this.costEl, traces, layout, CONFIG);
    await P.react(this.sigmaEl, [{
      type: 'scatter', mode: 'lines', name: 'step size σ', x, y: gens.map((g) => positive(g.sigma)),
      line: { color: COLORS.sigma, width: 1.8 },
    }], baseLayout({
      title: { text: 'CMA-ES step size σ (normalized)', x: 0, xanchor: 'left', font: { size: 14 } },
      xaxis: generationAxis(gens.length),
      yaxis: axis('σ (log scale)', { type: 'log', exponentformat: 'power' }),
      legend: legendBelow(this.sigmaEl, 280, { t: 36, b: 48 }),
      showlegend: true,
      uirevision: 'sigma',
    }), CONFIG);
    this.points = gens.length;
    this.describe(gens);
  }

  /** Each chart's one-line summary (and its data table, when open). */
  describe(gens) {
    const n = gens.length;
    const best = extent(gens.map((g) => (Number.isFinite(g.runBest) ? g.runBest : g.best)));
    describe(this.costEl, !n || !best ? 'No generation yet.'
      : n === 1 ? `Best cost ${fmtCost(best.first)} in the first generation.`
        : `Best cost ${best.last < best.first ? 'fell' : 'stayed'} from ${fmtCost(best.first)} to ${fmtCost(best.last)} over ${n} generations.`, 'generation');
    const sigma = extent(gens.map((g) => g.sigma));
    describe(this.sigmaEl, !sigma ? 'No step size yet.'
      : `Step size σ went from ${sigma.first.toPrecision(3)} to ${sigma.last.toPrecision(3)} over ${n} generation${n === 1 ? '' : 's'}.`, 'generation');
  }

  /** Appends generations (in index order) to the drawn traces. */
  async extend(gens, all = null) {
    if (!gens.length) return;
    const P = plotly();
    const newTerms = termsOf(gens).filter((t) => !this.terms.includes(t));
    if (newTerms.length) return false; // a term appeared: the caller re-renders
    const x = gens.map((g) => g.index);
    const xs = [];
    const ys = [];
    for (const b of BASE) { xs.push(x); ys.push(gens.map((g) => positive(g[b.key]))); }
    for (const t of this.terms) { xs.push(x); ys.push(gens.map((g) => positive(g.breakdown[t]))); }
    await P.extendTraces(this.costEl, { x: xs, y: ys }, xs.map((_, i) => i));
    await P.extendTraces(this.sigmaEl, { x: [x], y: [gens.map((g) => positive(g.sigma))] }, [0]);
    this.points += gens.length;
    if (this.points <= 11) {
      const ticks = generationAxis(this.points);
      const update = { 'xaxis.dtick': ticks.dtick ?? null, 'xaxis.tick0': ticks.tick0 ?? null };
      await P.relayout(this.costEl, update);
      await P.relayout(this.sigmaEl, update);
    }
    if (all) this.describe(all);
    return true;
  }

  purge() {
    const P = window.Plotly;
    if (!P) return;
    P.purge(this.costEl);
    P.purge(this.sigmaEl);
  }
}

/** Plotly shapes and annotations marking where each stage after the first began. */
export function stageMarks(stages) {
  const begun = (stages || []).filter((s) => s.index > 0 && Number.isInteger(s.firstGeneration));
  return {
    shapes: begun.map((s) => ({
      type: 'line', xref: 'x', yref: 'paper', x0: s.firstGeneration - 0.5, x1: s.firstGeneration - 0.5,
      y0: 0, y1: 1, line: { color: '#888', width: 1, dash: 'dash' },
    })),
    annotations: begun.map((s) => ({
      xref: 'x', yref: 'paper', x: s.firstGeneration - 0.5, y: 1, xanchor: 'left', yanchor: 'top',
      text: s.name, showarrow: false, font: { size: 10, color: '#555' },
    })),
  };
}

function termsOf(gens) {
  const seen = new Set();
  for (const g of gens) for (const k of Object.keys(g.breakdown || {})) seen.add(k);
  const ordered = TERM_ORDER.filter((t) => seen.has(t));
  for (const k of [...seen].sort()) if (!ordered.includes(k)) ordered.push(k);
  return ordered;
}
