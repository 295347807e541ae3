// A run's live events (SSE). EventSource reconnects by itself and sends Last-Event-ID; when the
// server refuses a reconnect (the stream is then CLOSED), this reopens it with ?last_event_id=
// after a back-off. Generations are handed over in index order exactly once: duplicates (a replay
// overlapping what the page has) are dropped and a gap is filled from the REST history first.
import { api, eventsUrl, normalizeGeneration } from './api.js';
import { TERMINAL } from './catalogue.js';

export class RunStream {
  /**
   * handlers: onGenerations(list of normalized generations, in order), onProgress(data),
   * onState(data), onRecording(data), onStatus('connecting'|'live'|'reconnecting'|'closed').
   * lastIndex: the highest generation index already on the page (-1 for none).
   */
  constructor(runId, handlers, { lastIndex = -1, lastEventId = 0 } = {}) {
    this.runId = runId;
    this.handlers = handlers;
    this.lastIndex = lastIndex;
    this.lastEventId = lastEventId;
    this.es = null;
    this.closed = false;
    this.retry = 1000;
    this.retryTimer = null;
    this.chain = Promise.resolve();
  }

  start() {
    if (this.closed) return;
    this.status('connecting');
    const es = new EventSource(eventsUrl(this.runId, this.lastEventId));
    this.es = es;
    es.addEventListener('open', () => { this.retry = 1000; this.status('live'); });
    es.addEventListener('error', () => {
      if (this.closed) return;
      if (es.readyState === EventSource.CLOSED) {
        this.status('reconnecting');
        clearTimeout(this.retryTimer);
        this.retryTimer = setTimeout(() => this.start(), this.retry);
        this.retry = Math.min(this.retry * 2, 15000);
      } else {
        this.status('reconnecting');
      }
    });
    es.addEventListener('generation', (ev) => this.enqueue(ev, (data) => this.onGeneration(data)));
    es.addEventListener('recording', (ev) => this.enqueue(ev, (data) => this.handlers.onRecording?.(data)));
    es.addEventListener('state', (ev) => this.enqueue(ev, (data) => {
      this.handlers.onState?.(data);
      if (TERMINAL.has(String(data.state).toLowerCase())) this.close();
    }));
  }

  /** Events are handled one after another (a gap fill is asynchronous). */
  enqueue(ev, fn) {
    const id = Number(ev.lastEventId);
    if (Number.isFinite(id) && id > this.lastEventId) this.lastEventId = id;
    let data;
    try { data = JSON.parse(ev.data); } catch { return; }
    this.chain = this.chain.then(() => fn(data)).catch((err) => console.error(err));
  }

  async onGeneration(data) {
    const g = normalizeGeneration(data.generation || data);
    if (data.progress || data.best_cost !== undefined) this.handlers.onProgress?.(data);
    if (!(g.index > this.lastIndex)) return; // a duplicate
    const batch = [];
    if (g.index > this.lastIndex + 1) {
      // A gap: read what is missing from the history before this one.
      const res = await api.generations(this.runId, { since: this.lastIndex + 1 });
      for (const item of res.items || []) {
        const gi = normalizeGeneration(item);
        if (gi.index > this.lastIndex && gi.index < g.index) batch.push(gi);
      }
    }
    batch.push(g);
    this.lastIndex = g.index;
    this.handlers.onGenerations?.(batch);
  }

  status(s) { this.handlers.onStatus?.(s); }

  close() {
    this.closed = true;
    clearTimeout(this.retryTimer);
    if (this.es) this.es.close();
    this.status('closed');
  }
}
