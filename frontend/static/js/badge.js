// A run's state as a badge (the runs list and the run page).
import { h } from './dom.js';
import * as fmt from './format.js';

export function stateBadge(state) {
  const s = fmt.stateName(state);
  return h('span', { class: `badge state-${s}`, text: s || 'unknown' });
}
