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
  const describe = (recording, bestGen) => {
    const newer = bestGen && bestGen.index > recording.generation
      ? ` The best so far is generation ${bestGen.index} (cost ${fmt.cost(bestGen.best)}); its recording follows.`
      : '';
    note.textContent = `Best of generation ${recording.generation}, cost ${fmt.cost(recording.cost)}.${newer}`;
  };

  return {
    element,
    /** `bestGen`: the run's best generation so far, when known (it may be newer than the recording). */
    show(recording, modelXml, bestGen = null) {
      if (recording && recording.trajectories) {
        replay.load(recording.trajectories, modelXml);
        describe(recording, bestGen);
      } else {
        replay.load(null, null);
      }
    },
    /** Only the note (which generation is shown, and whether the best moved on). */
    note(recording, bestGen) { if (recording && recording.trajectories) describe(recording, bestGen); },
    error(message) { note.textContent = message; },
    destroy() { replay.destroy(); },
  };
}
