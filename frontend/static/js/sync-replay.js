// Replays of several recorded gaits side by side, synchronized by gait cycle: one clock in
// strides drives every player (replay.js's Replay, its own controls left out), and each gait
// shows the same phase of its own stride (right heel strike to right heel strike), so that the
// strides line up whatever each gait's cadence.
import { h } from './dom.js';
import { Replay, stopPlayback } from './replay.js';

/** Right heel strikes of a recording, as [start, end] pairs of its complete strides (s). */
export function strides(recording) {
  const strikes = (((recording || {}).events || {}).heel_strikes || {}).right || [];
  const out = [];
  for (let k = 0; k + 1 < strikes.length; k += 1) if (strikes[k + 1] > strikes[k]) out.push([strikes[k], strikes[k + 1]]);
  return out;
}

/**
 * The time (s since the recording's first sample) at `phase` strides into a gait: its stride
 * `floor(phase)` (counted modulo its strides) at the fraction `phase % 1`; a gait without a
 * complete stride runs on in time, `period` seconds a stride, looping over the recording.
 */
export function timeAtPhase(gait, phase, period) {
  const whole = Math.floor(phase);
  const fraction = phase - whole;
  if (!gait.strides.length) return gait.duration > 0 ? (phase * period) % gait.duration : 0;
  const [start, end] = gait.strides[whole % gait.strides.length];
  return start + fraction * (end - start) - gait.t0;
}

export class SyncReplays {
  /** root: where the players and the shared controls go. */
  constructor(root) {
    this.root = root;
    this.gaits = [];
    this.phase = 0;
    this.playing = false;
    this.raf = null;
    this.onDraw = null; // (times: s since each recording's start) after each synchronized draw
    this.grid = h('div', { class: 'compare-replays', id: 'compare-replays' });
    this.playBtn = h('button', { type: 'button', class: 'btn', id: 'sync-play', aria: { pressed: 'false' }, text: 'Play' });
    this.scrub = h('input', { type: 'range', id: 'sync-phase', min: '0', max: '100', step: '1', value: '0' });
    this.out = h('output', { class: 'replay-time', id: 'sync-phase-out', for: 'sync-phase', text: '0 %' });
    this.speedSel = h('select', { id: 'sync-speed' },
      [['0.25', '¼×'], ['0.5', '½×'], ['1', '1×'], ['2', '2×']].map(([v, t]) => h('option', { value: v, text: t, selected: v === '1' })));
    this.note = h('p', { class: 'muted small', id: 'sync-note' });
    root.append(this.grid,
      h('div', { class: 'replay-controls' }, this.playBtn,
        h('label', { for: 'sync-phase', class: 'small', text: 'Gait cycle' }), this.scrub, this.out,
        h('label', { for: 'sync-speed', class: 'small', text: 'Speed' }), this.speedSel),
      this.note);
    this.playBtn.addEventListener('click', () => (this.playing ? this.pause() : this.play()));
    this.scrub.addEventListener('input', () => {
      this.pause();
      this.phase = Math.floor(this.phase) + Number(this.scrub.value) / 100;
      this.draw();
    });
  }

  /** One player per item: {label, color, recording (with trajectories and events), modelXml}. */
  load(items) {
    this.destroy();
    this.grid.replaceChildren();
    this.gaits = items.map((item, i) => {
      const box = h('div', { class: 'replay compare-replay', dataset: { run: String(item.id) } });
      const title = h('h3', { class: 'compare-replay-title' }, item.swatch || null, h('span', { text: item.label }));
      const figure = h('div', { class: 'compare-replay-item' }, title, box);
      this.grid.append(figure);
      const replay = new Replay(box);
      // the shared controls drive every player: each one's own are left out (and with them
      // their ids, which would repeat)
      box.querySelector('.replay-controls')?.remove();
      replay.side.setAttribute('aria-label', `Side view of ${item.label}`);
      replay.front.setAttribute('aria-label', `Front view of ${item.label}`);
      const trajectories = item.recording ? item.recording.trajectories : null;
      replay.load(trajectories, item.modelXml || null, item.recording ? item.recording.world : null);
      const time = (trajectories && trajectories.time) || [0];
      return {
        replay, index: i, strides: strides(item.recording), t0: time[0], duration: time[time.length - 1] - time[0],
      };
    });
    const periods = this.gaits.flatMap((g) => g.strides.map(([a, b]) => b - a));
    this.period = periods.length ? periods.reduce((s, p) => s + p, 0) / periods.length : 1;
    const counts = this.gaits.filter((g) => g.strides.length).map((g) => g.strides.length);
    this.count = counts.length ? Math.min(...counts) : 1;
    const unsynced = this.gaits.filter((g) => !g.strides.length).length;
    this.note.textContent = `${this.count} stride${this.count === 1 ? '' : 's'} of each gait, every one from a right heel strike, at the mean stride time ${this.period.toFixed(2)} s × speed.`
      + (unsynced ? ` ${unsynced} gait${unsynced === 1 ? ' has' : 's have'} no complete stride and run${unsynced === 1 ? 's' : ''} on in time.` : '');
    this.phase = 0;
    this.draw();
  }

  draw() {
    const fraction = this.phase - Math.floor(this.phase);
    this.scrub.value = String(Math.round(fraction * 100));
    this.out.textContent = `stride ${Math.floor(this.phase) + 1} of ${this.count}, ${Math.round(fraction * 100)} %`;
    for (const g of this.gaits) {
      g.replay.t = Math.max(0, Math.min(g.duration, timeAtPhase(g, this.phase, this.period)));
      g.replay.draw();
    }
    if (this.onDraw) this.onDraw(this.gaits.map((g) => g.replay.t));
  }

  play() {
    if (!this.gaits.length || this.playing) return;
    this.playing = true;
    this.playBtn.textContent = 'Pause';
    this.playBtn.setAttribute('aria-pressed', 'true');
    let last = null;
    const tick = (now) => {
      if (!this.playing) return;
      if (last !== null) {
        this.phase += ((now - last) / 1000) * (Number(this.speedSel.value) || 1) / this.period;
        if (this.phase >= this.count) this.phase -= this.count; // loop
      }
      last = now;
      this.draw();
      this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }

  pause() {
    stopPlayback(this);
  }

  destroy() {
    this.pause();
    for (const g of this.gaits) g.replay.destroy();
  }
}
