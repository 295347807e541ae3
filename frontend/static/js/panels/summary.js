// The summary of the best gait beside human figures: from its recording when there is one,
// else from the best generation's metrics.
import { h } from '../dom.js';
import * as fmt from '../format.js';
import { renderSummary } from '../summary.js';

export function summaryPanel() {
  const box = h('div', { id: 'summary' });
  const element = h('section', { class: 'panel summary-panel', 'aria-labelledby': 'summary-title' },
    h('h2', { id: 'summary-title', text: 'Summary of the best gait' }), box);

  return {
    element,
    show(run, recording, bestGen) {
      if (recording && recording.metrics && bestGen && bestGen.index > recording.generation) {
        // the best improved after its last recording: show the best's own figures, and say so
        renderSummary(box, bestGen.metrics, { gait: run.gait, targetSpeed: run.targetSpeed, source: `Best so far (generation ${bestGen.index}, cost ${fmt.cost(bestGen.best)}); its recording follows, the plots and the replay show generation ${recording.generation}` });
      } else if (recording && recording.metrics) {
        renderSummary(box, recording.metrics, { gait: run.gait, targetSpeed: run.targetSpeed, source: `Best gait (generation ${recording.generation}, cost ${fmt.cost(recording.cost)})`, human: recording.human });
      } else if (bestGen) {
        renderSummary(box, bestGen.metrics, { gait: run.gait, targetSpeed: run.targetSpeed, source: `Best so far (generation ${bestGen.index}, cost ${fmt.cost(bestGen.best)})` });
      } else {
        renderSummary(box, null, {});
      }
    },
  };
}
