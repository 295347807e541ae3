// The replay of the best gait's recording on the run's compiled model.
import { h } from '../dom.js';
import * as fmt from '../format.js';
import { Replay } from '../replay.js';

export function replayPanel() {
  const box = h('div', { class: 'replay', id: 'replay', tabindex: '0', aria: { label: 'Replay of the best gait; space plays or pauses' } });
  const note = h('p', { class: 'muted small', id: 'recording-note' });
  const element = h('section', { class: 'panel replay-panel', 'aria-labelledby': 'replay-title' },
    h('h2', { id: 'replay-title', text: 'Replay of the best gait' }), box, note);
  const replay = new Replay(box);

  return {
    element,
    show(recording, modelXml) {
      if (recording && recording.trajectories) {
        replay.load(recording.trajectories, modelXml);
        note.textContent = `Best of generation ${recording.generation}, cost ${fmt.cost(recording.cost)}.`;
      } else {
        replay.load(null, null);
      }
    },
    error(message) { note.textContent = message; },
    destroy() { replay.destroy(); },
  };
}
