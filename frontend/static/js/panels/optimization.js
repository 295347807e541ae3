// The optimization panel: cost per generation (log scale) and CMA-ES's step size, from the
// history and then live.
import { h } from '../dom.js';
import { CostPlots } from '../plots/cost.js';

export function optimizationPanel() {
  const costDiv = h('div', { class: 'plot cost-plot', id: 'cost-plot', role: 'img', aria: { label: 'Cost per generation, log scale' } });
  const sigmaDiv = h('div', { class: 'plot sigma-plot', id: 'sigma-plot', role: 'img', aria: { label: 'CMA-ES step size per generation' } });
  const note = h('p', { class: 'muted small', id: 'history-note' });
  const element = h('section', { class: 'panel cost-panel', 'aria-labelledby': 'cost-title' },
    h('h2', { id: 'cost-title', text: 'Optimization' }), costDiv, sigmaDiv, note);
  const plots = new CostPlots(costDiv, sigmaDiv);

  return {
    element,
    /** The whole history (normalized generations), with `res` the listing's answer. */
    async history(gens, res) {
      await plots.render(gens);
      note.textContent = res.downsampled
        ? `${res.total} generations, ${gens.length} drawn (downsampled, keeping the first, the last and the best).`
        : `${gens.length} generation${gens.length === 1 ? '' : 's'}.`;
    },
    /** Live generations appended to `gens` (which already holds them). */
    async extend(batch, gens, total) {
      const ok = await plots.extend(batch);
      if (!ok) await plots.render(gens);
      note.textContent = `${total} generations; live.`;
    },
    purge() { plots.purge(); },
  };
}
