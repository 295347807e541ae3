// The gait cycle panel: joint angles and ground reaction force of the best gait against the
// human bands (the shipped walking bands, or a band file the user loads).
import { bandsFromCsv } from '../bands.js';
import { h } from '../dom.js';
import * as fmt from '../format.js';
import { renderGaitPlotsAgainst } from '../plots/gait.js';
import { gaitCycle } from './cycle.js';
import { sourceName } from './source.js';

export function gaitPanel({ onBandsChanged }) {
  const grid = h('div', { class: 'gait-grid', id: 'gait-plots' });
  const note = h('p', { class: 'muted small', id: 'gait-note' });
  const bandFile = h('input', { type: 'file', id: 'band-file', accept: '.csv,text/csv' });
  const bandReset = h('button', { type: 'button', class: 'btn small', text: 'Use the shipped walking bands', hidden: true });
  const bandError = h('p', { class: 'field-error', id: 'band-file-error', 'aria-live': 'polite' });
  bandFile.setAttribute('aria-describedby', 'band-file-hint band-file-error');
  const element = h('section', { class: 'panel', 'aria-labelledby': 'gait-title' },
    h('h2', { id: 'gait-title', text: 'Gait of the best over the gait cycle' }),
    h('div', { class: 'band-loader' },
      h('label', { for: 'band-file', text: 'Human band file (CSV)' }), bandFile, bandReset,
      h('p', { class: 'hint', id: 'band-file-hint', text: 'Columns as in data/reference/walking_normative_bands.csv: gait_cycle_percent, then NAME_min, NAME_mean, NAME_max. Use one for running, for which no band is shipped.' }),
      bandError),
    note, grid);
  let userBands = null;
  let source = null; // a warm-started run's source recording, overlaid when it has a gait cycle

  bandFile.addEventListener('change', async () => {
    bandError.textContent = '';
    const file = bandFile.files && bandFile.files[0];
    if (!file) return;
    try {
      userBands = bandsFromCsv(await file.text(), file.name);
      bandReset.hidden = false;
      bandFile.removeAttribute('aria-invalid');
    } catch (err) {
      bandError.textContent = err.message;
      bandFile.setAttribute('aria-invalid', 'true');
      return;
    }
    await onBandsChanged();
  });
  bandReset.addEventListener('click', async () => {
    userBands = null;
    bandFile.value = '';
    bandReset.hidden = true;
    await onBandsChanged();
  });

  return {
    element,
    /** The gait the run started from (its recording document), or null. */
    setSource(document) { source = document; },
    async show(run, recording, apiBands) {
      const bands = userBands || (run.gait === 'walk' ? apiBands : null);
      const { cycle, strides, usable } = gaitCycle(recording);
      const notes = [];
      if (!recording) notes.push('No recording of the best gait yet: it is made when the best improves.');
      else if (!cycle || strides === 0) notes.push('The recorded best gait has no complete stride yet; the human bands are shown alone.');
      else notes.push(`Simulation: mean over ${strides ?? 'the'} complete stride${strides === 1 ? '' : 's'} of the best of generation ${recording.generation} (cost ${fmt.cost(recording.cost)}).`);
      if (!bands) notes.push('No human band for running is shipped: load a band file to compare.');
      else notes.push(`Bands: ${bands.source}.`);
      const from = source ? gaitCycle(source).usable : null;
      if (from) notes.push(`Dashed purple: the gait it started from, ${sourceName(source)}.`);
      note.textContent = notes.join(' ');
      await renderGaitPlotsAgainst(grid, usable, bands, from ? { cycle: from, name: sourceName(source) } : null, { planar: run.planar });
    },
  };
}
