// The generation picker: which recorded best the gait, muscle, summary and replay panels show,
// the latest (following each new recording) or any kept one (GET /api/runs/{id}/recordings).
import { h, replace } from '../dom.js';
import * as fmt from '../format.js';

export const LATEST = 'latest';

/** onPick(value): LATEST or a generation index (a number), chosen by the user. */
export function recordingPicker({ onPick }) {
  const select = h('select', { id: 'recording-picker', disabled: true, aria: { describedby: 'recording-picker-hint' } });
  const hint = h('p', { class: 'hint', id: 'recording-picker-hint' });
  const element = h('div', { class: 'panel picker-panel', id: 'recording-pick' },
    h('div', { class: 'field inline' },
      h('label', { for: select.id, text: 'Recorded best shown' }), select, hint));
  let items = [];

  select.addEventListener('change', () => onPick(select.value === LATEST ? LATEST : Number(select.value)));

  function label(r) {
    const parts = [`cost ${fmt.cost(r.cost)}`];
    const m = r.metrics || {};
    if (m.mean_speed !== undefined && m.mean_speed !== null) parts.push(fmt.withUnit(m.mean_speed, 'm/s'));
    if (m.fall_time !== undefined) parts.push(m.fall_time === null ? 'no fall' : `falls at ${fmt.withUnit(m.fall_time, 's', 1)}`);
    return `Generation ${r.generation}${r.stage ? ` (stage ${r.stage + 1})` : ''}: ${parts.join(', ')}`;
  }

  return {
    element,
    get value() { return select.value === LATEST ? LATEST : Number(select.value); },
    /** The recordings (oldest first, as listed) and the value chosen: the options redrawn. */
    update(list, chosen) {
      items = [...list].sort((a, b) => b.generation - a.generation);
      const latest = items[0];
      const options = [h('option', { value: LATEST, text: latest ? `Latest: ${label(latest)}` : 'Latest (none recorded yet)' })];
      for (const r of items) options.push(h('option', { value: String(r.generation), text: label(r) }));
      if (chosen !== LATEST && !items.some((r) => r.generation === chosen)) {
        // shown, though no longer kept: it stays until another is chosen
        options.push(h('option', { value: String(chosen), text: `Generation ${chosen} (no longer kept)` }));
      }
      replace(select, options);
      select.value = String(chosen);
      select.disabled = items.length === 0;
      hint.textContent = items.length
        ? `${items.length} recorded best${items.length === 1 ? '' : 's'} kept; the latest follows new recordings, an older one stays shown.`
        : 'A best is recorded when it improves.';
    },
  };
}
