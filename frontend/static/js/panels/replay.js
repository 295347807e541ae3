// The replay of the best gait's recording on the run's compiled model: the 2D side and front
// views, or the 3D view (../replay3d.js, three.js loaded when it is first chosen).
import { h } from '../dom.js';
import * as fmt from '../format.js';
import { Replay } from '../replay.js';
import { Replay3D } from '../replay3d.js';

/** `runId`: names the video file a 3D replay is saved to. */
export function replayPanel({ runId = null } = {}) {
  const box = h('div', { class: 'replay', id: 'replay', tabindex: '0', aria: { label: 'Replay of the best gait; space plays or pauses' } });
  const box3d = h('div', { class: 'replay replay3d', id: 'replay3d', hidden: true });
  const note = h('p', { class: 'muted small', id: 'recording-note' });
  const button = (mode, text) => h('button', { type: 'button', class: 'btn small', dataset: { mode }, aria: { pressed: String(mode === '2d') }, text });
  const buttons = [button('2d', '2D views'), button('3d', '3D view')];
  const toggle = h('div', { class: 'replay-mode', role: 'group', aria: { label: 'Replay view' } }, buttons);
  const element = h('section', { class: 'panel replay-panel', 'aria-labelledby': 'replay-title' },
    h('div', { class: 'panel-head' }, h('h2', { id: 'replay-title', text: 'Replay of the best gait' }), toggle),
    box, box3d, note);
  const replay = new Replay(box);
  let replay3d = null;
  let mode = '2d';
  let shown = { recording: null, modelXml: null };
  const describe = (recording, bestGen) => {
    const newer = bestGen && bestGen.index > recording.generation
      ? ` The best so far is generation ${bestGen.index} (cost ${fmt.cost(bestGen.best)}); its recording follows.`
      : '';
    note.textContent = `Best of generation ${recording.generation}, cost ${fmt.cost(recording.cost)}.${newer}`;
  };

  const load3d = async () => {
    if (!replay3d) replay3d = new Replay3D(box3d, { label: '3D view of the best gait' });
    const { recording, modelXml } = shown;
    replay3d.filename = `run-${runId ?? 'gait'}${recording ? `-generation-${recording.generation}` : ''}`;
    try {
      await replay3d.load(recording && recording.trajectories ? [{ trajectories: recording.trajectories, modelXml, world: recording.world }] : []);
    } catch (err) {
      replay3d.note.textContent = err.message;
    }
  };

  const setMode = async (next) => {
    mode = next;
    for (const b of buttons) b.setAttribute('aria-pressed', String(b.dataset.mode === mode));
    box.hidden = mode !== '2d';
    box3d.hidden = mode !== '3d';
    if (mode === '3d') { replay.pause(); await load3d(); } else if (replay3d) replay3d.pause();
  };
  for (const b of buttons) b.addEventListener('click', () => setMode(b.dataset.mode));

  return {
    element,
    /** `bestGen`: the run's best generation so far, when known (it may be newer than the recording). */
    show(recording, modelXml, bestGen = null) {
      shown = { recording, modelXml };
      if (recording && recording.trajectories) {
        replay.load(recording.trajectories, modelXml, recording.world);
        describe(recording, bestGen);
      } else {
        replay.load(null, null);
      }
      if (mode === '3d') load3d();
    },
    /** Only the note (which generation is shown, and whether the best moved on). */
    note(recording, bestGen) { if (recording && recording.trajectories) describe(recording, bestGen); },
    error(message) { note.textContent = message; },
    destroy() { replay.destroy(); if (replay3d) replay3d.destroy(); },
  };
}
