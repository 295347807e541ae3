// A run's live events (SSE), read with fetch so that the credential travels in the
// Authorization header, never in the URL (EventSource cannot send headers). The bytes go through
// a maintained text/event-stream parser (vendor/eventsource-parser.js). A stream that ends or
// breaks before the run's terminal state is reopened with Last-Event-ID after a back-off; a
// refused credential or a run that is not there (401, 403, 404) closes it for good.
// Generations are handed over in index order exactly once: duplicates (a replay overlapping what
// the page has) are dropped and a gap is filled from the REST history first.
import { api, authHeaders, buildUrl, normalizeGeneration } from './api.js';
import { TERMINAL } from './catalogue.js';
import { createParser } from './vendor/eventsource-parser.js';

const FINAL_STATUS = new Set([401, 403, 404]);

export class RunStream {
  /**
   * handlers: onGenerations(list of normalized generations, in order), onProgress(data),
   * onState(data), onRecording(data), onStatus('connecting'|'live'|'reconnecting'|'closed'),
   * onRefused(status) when the server refuses the stream for good.
   * lastIndex: the highest generation index already on the page (-1 for none).
   */
  constructor(runId, handlers, { lastIndex = -1, lastEventId = 0 } = {}) {
    this.runId = runId;
    this.handlers = handlers;
    this.lastIndex = lastIndex;
    this.lastEventId = lastEventId;
    this.closed = false;
    this.retry = 1000;
    this.serverRetry = null;
    this.retryTimer = null;
    this.abort = null;
    this.chain = Promise.resolve();
  }

  start() {
    if (this.closed) return;
    this.status('connecting');
    this.read().then((again) => {
      if (this.closed) return;
      if (!again) { this.close(); return; }
      this.status('reconnecting');
      clearTimeout(this.retryTimer);
      this.retryTimer = setTimeout(() => this.start(), Math.max(this.retry, this.serverRetry || 0));
      this.retry = Math.min(this.retry * 2, 15000);
    });
  }

  /** One connection; resolves true when it is to be reopened, false when it is done. */
  async read() {
    const abort = new AbortController();
    this.abort = abort;
    const headers = { ...authHeaders(), Accept: 'text/event-stream' };
    if (this.lastEventId > 0) headers['Last-Event-ID'] = String(this.lastEventId);
    let res;
    try {
      res = await fetch(buildUrl(`/runs/${encodeURIComponent(this.runId)}/events`), {
        headers, signal: abort.signal, cache: 'no-store',
      });
    } catch {
      return !this.closed; // the network or the server is away: try again
    }
    if (!res.ok || !res.body) {
      if (FINAL_STATUS.has(res.status)) {
        this.handlers.onRefused?.(res.status);
        return false;
      }
      return true;
    }
    this.retry = 1000;
    this.status('live');
    const parser = createParser({
      onEvent: (ev) => this.dispatch(ev),
      onRetry: (ms) => { this.serverRetry = ms; },
    });
    const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
    try {
      for (;;) {
        const { value, done } = await reader.read();
        if (done || this.closed) break;
        parser.feed(value);
      }
    } catch {
      // a broken connection (or our own abort): reopened below unless closed
    } finally {
      reader.releaseLock?.();
    }
    await this.chain; // a terminal state event closes the stream before it could reopen
    return !this.closed;
  }

  dispatch(ev) {
    const kind = ev.event || 'message';
    if (kind === 'generation') this.enqueue(ev, (data) => this.onGeneration(data));
    else if (kind === 'recording') this.enqueue(ev, (data) => this.handlers.onRecording?.(data));
    else if (kind === 'stage') this.enqueue(ev, (data) => this.handlers.onStage?.(data));
    else if (kind === 'state') {
      this.enqueue(ev, (data) => {
        this.handlers.onState?.(data);
        if (TERMINAL.has(String(data.state).toLowerCase())) this.close();
      });
    }
  }

  /** Events are handled one after another (a gap fill is asynchronous). */
  enqueue(ev, fn) {
    const id = Number(ev.id);
    if (ev.id !== undefined && Number.isFinite(id)) {
      if (id <= this.lastEventId) return; // delivered before this reconnect
      this.lastEventId = id;
    }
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
    if (this.closed) return;
    this.closed = true;
    clearTimeout(this.retryTimer);
    if (this.abort) this.abort.abort();
    this.status('closed');
  }
}
