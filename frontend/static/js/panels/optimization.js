// The optimization panel: cost per generation (log scale) and CMA-ES's step size, from the
// history and then live.
import { h } from '../dom.js';
import { CostPlots } from '../plots/cost.js';

const countText = (n) => `${n} generation${n === 1 ? '' : 's'}.`;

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
    /** Generations appended to `gens` (which already holds them); `live`: whether the run
     * still goes (a finished run's last generations arrive after it ended). */
    async extend(batch, gens, total, live = true) {
      const ok = await plots.extend(batch, gens);
      if (!ok) await plots.render(gens);
      note.textContent = live ? `${total} generations; live.` : countText(total);
    },
    /** The run's stages: their boundaries marked on the cost curve. */
    async stages(list) { await plots.setStages(list); },
    /** The run ended: the history is complete, no longer live. */
    ended(total) { note.textContent = countText(total); },
    purge() { plots.purge(); },
  };
}
