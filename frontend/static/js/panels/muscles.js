// The muscles panel: activations and metabolic power per muscle, over the gait cycle (or over
// time when the recording has no complete stride).
import { h } from '../dom.js';
import { renderActivations, renderMetabolic } from '../plots/gait.js';
import { gaitCycle } from './cycle.js';

export function musclesPanel() {
  const actDiv = h('div', { class: 'plot', id: 'activation-plot', role: 'img', aria: { label: 'Muscle activations over the gait cycle' } });
  const metDiv = h('div', { class: 'plot', id: 'metabolic-plot', role: 'img', aria: { label: 'Metabolic power per muscle' } });
  const element = h('section', { class: 'panel', 'aria-labelledby': 'muscle-title' },
    h('h2', { id: 'muscle-title', text: 'Muscles' }), actDiv, metDiv);

  return {
    element,
    async show(recording) {
      const { usable } = gaitCycle(recording);
      const traj = recording ? recording.trajectories : null;
      await renderActivations(actDiv, usable, usable ? null : traj);
      await renderMetabolic(metDiv, usable, usable ? null : traj);
    },
  };
}
