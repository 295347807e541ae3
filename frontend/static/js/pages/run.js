// The run page (and the read-only share page): it loads the run, its history, its latest
// recording and its live events, and hands them to the panels (../panels/), which draw.
import { api, may, normalizeGeneration, normalizeRun } from '../api.js';
import { bandsFromApi } from '../bands.js';
import { h, replace } from '../dom.js';
import * as fmt from '../format.js';
import { gaitPanel } from '../panels/gait.js';
import { headerPanel } from '../panels/header.js';
import { musclesPanel } from '../panels/muscles.js';
import { optimizationPanel } from '../panels/optimization.js';
import { LATEST, recordingPicker } from '../panels/recordings.js';
import { organisePanel } from '../panels/organise.js';
import { replayPanel } from '../panels/replay.js';
import { sharesPanel } from '../panels/shares.js';
import { sourcePanel } from '../panels/source.js';
import { summaryPanel } from '../panels/summary.js';
import { RunStream } from '../stream.js';
import { imageDownload } from '../plots/export.js';
import { loadPlotly } from '../plots/common.js';

const HISTORY_POINTS = 1000; // points of a history read at once (the server downsamples)
const REDRAW_AFTER = 4000; // live points appended before the history is re-read downsampled

let bandsCache = null;

export async function runPage(main, { runId, shareToken }) {
  const readOnly = Boolean(shareToken);
  let run;
  if (readOnly) {
    const shared = await api.shareRun(shareToken);
    run = normalizeRun(shared.run);
    runId = shared.run_id ?? run.id;
  } else {
    run = normalizeRun(await api.run(runId));
  }
  document.title = `Run #${run.id}${readOnly ? ' (shared)' : ''} · gaitlab`;

  // ---- state of the page -----------------------------------------------------------------
  let gens = [];
  let appended = 0;
  let bestGen = null;
  let recording = null;
  let recordings = []; // the kept recordings, as listed
  let picked = LATEST; // the recording the user chose to see: LATEST follows new ones
  let pickSeq = 0;
  let modelXml = null;
  let modelTried = false;
  let apiBands = null;
  let stream = null;
  let disposed = false;
  let pending = [];
  let flushScheduled = false;
  let flushing = Promise.resolve();
  let recordingTimer = null;

  // ---- the panels --------------------------------------------------------------------------
  const header = headerPanel({
    getRun: () => run,
    runId,
    readOnly,
    onChanged: (changed) => {
      run = changed;
      header.update();
      if (!fmt.TERMINAL.has(run.state) && (!stream || stream.closed)) openStream();
    },
  });
  const shares = !readOnly && may(run, 'share') ? sharesPanel({ runId }) : null;
  const organise = organisePanel({
    getRun: () => run,
    runId,
    readOnly,
    onChanged: (changed) => { run = changed; header.update(); organise.update(); },
  });
  const optimization = optimizationPanel();
  const summary = summaryPanel();
  const replay = replayPanel({ runId });
  const gait = gaitPanel({ onBandsChanged: () => renderRecording() });
  const muscles = musclesPanel();
  const picker = recordingPicker({ onPick: (value) => pick(value) });
  const against = sourcePanel();
  // a run from a controller or another run's best: the gait it started from, once a worker has
  // recorded it (when it starts the run)
  const fromSource = Boolean(run.warmStart && (run.warmStart.controller || run.warmStart.run_id));
  let source = null;

  replace(main,
    header.element,
    h('div', { class: 'page-tools' }, imageDownload(main, `run-${run.id}-charts.png`)),
    organise.element,
    shares ? shares.element : null,
    h('div', { class: 'run-grid' }, optimization.element, summary.element),
    against.element,
    picker.element,
    replay.element,
    gait.element,
    muscles.element);

  // a best the user picked is shown as it is; the latest says when the best moved on from it
  const newerBest = () => (picked === LATEST ? bestGen : null);
  const showSummary = () => summary.show(run, recording, newerBest());

  // ---- history and live generations --------------------------------------------------------
  function trackBest(list) {
    for (const g of list) if (Number.isFinite(g.best) && (!bestGen || g.best < bestGen.best)) bestGen = g;
  }

  async function loadHistory() {
    const res = await api.generations(runId, { max_points: HISTORY_POINTS });
    gens = (res.items || []).map(normalizeGeneration);
    appended = 0;
    trackBest(gens);
    await optimization.stages(run.stages);
    await optimization.history(gens, res);
    return gens.length ? gens[gens.length - 1].index : -1;
  }

  function onGenerations(batch) {
    pending.push(...batch);
    if (flushScheduled) return;
    flushScheduled = true;
    requestAnimationFrame(() => { flushing = flushing.then(flush).catch((err) => console.error(err)); });
  }

  /** Draws the pending generations; one flush at a time, each generation once. */
  async function flush() {
    flushScheduled = false;
    if (disposed || !pending.length) return;
    const lastDrawn = gens.length ? gens[gens.length - 1].index : -1;
    const batch = pending.filter((g) => g.index > lastDrawn);
    pending = [];
    if (!batch.length) return;
    gens.push(...batch);
    trackBest(batch);
    appended += batch.length;
    const last = batch[batch.length - 1];
    run.generation = Math.max(run.generation || 0, last.index + 1);
    if (appended > REDRAW_AFTER) {
      const lastIndex = await loadHistory();
      if (stream && lastIndex > stream.lastIndex) stream.lastIndex = lastIndex;
    } else {
      await optimization.extend(batch, gens, run.generation, !fmt.TERMINAL.has(run.state));
    }
    header.update();
    if (!recording) showSummary();
    else if (bestGen && bestGen.index > recording.generation) renderRecordingNotes();
  }

  /** The summary and the replay's note, when the best moved on from the recording shown. */
  function renderRecordingNotes() {
    showSummary();
    replay.note(recording, newerBest());
  }

  function openStream() {
    const lastIndex = gens.length ? gens[gens.length - 1].index : -1;
    if (stream) stream.close();
    stream = new RunStream(runId, {
      onGenerations,
      onProgress: (data) => {
        if (data.progress) {
          run.generation = data.progress.generation ?? run.generation;
          run.maxGenerations = data.progress.max_generations ?? run.maxGenerations;
        }
        if (data.best_cost !== undefined && data.best_cost !== null) run.bestCost = data.best_cost;
      },
      onState: async (data) => {
        run.state = String(data.state).toLowerCase();
        if (fmt.TERMINAL.has(run.state)) optimization.ended(gens.length ? gens[gens.length - 1].index + 1 : 0);
        if (data.stop_reason) run.stopReason = data.stop_reason;
        if (data.error) run.error = data.error;
        run.allowedActions = []; // until the API says what the new state allows
        header.update();
        try { run = normalizeRun(await api.run(runId)); header.update(); } catch { /* keep what the event said */ }
        // a run's final best is recorded before its terminal event (a cancelled run's while
        // it is CANCELLING): the recording event came first, read it now
        if (fmt.TERMINAL.has(run.state)) { clearTimeout(recordingTimer); await loadRecording(); }
      },
      onRecording: () => scheduleRecording(),
      onStage: async (data) => {
        run.stage = data.stage;
        const known = run.stages.find((s) => s.index === data.stage);
        if (known) known.firstGeneration = data.generation;
        await optimization.stages(run.stages);
        header.update();
      },
      onStatus: (s) => header.status(s),
    }, { lastIndex });
    stream.start();
  }

  // ---- recording: gait plots, summary, replay ----------------------------------------------
  function scheduleRecording() {
    clearTimeout(recordingTimer);
    recordingTimer = setTimeout(() => loadRecording(), 300);
  }

  async function readModel() {
    if (modelTried) return;
    modelTried = true;
    try { modelXml = await api.model(runId); } catch { modelXml = null; }
  }

  /** The kept recordings, and the latest unless the user picked another (the list is asked
   * first, so that a run without a recording yet costs no failed request). */
  async function loadRecording() {
    const seq = ++pickSeq;
    try {
      recordings = await api.recordings(runId);
      picker.update(recordings, picked);
      if (picked !== LATEST) return; // a best the user picked stays shown
      const latest = recordings.length ? recordings[recordings.length - 1].generation : null;
      if (recording && recording.generation === latest) return; // already shown
      const next = latest === null ? null : await api.recording(runId, LATEST);
      if (seq !== pickSeq) return; // another choice was made meanwhile
      recording = next;
    } catch (err) {
      if (err.status !== 404) replay.error(`Could not read the recording: ${err.message}`);
      if (seq !== pickSeq) return;
      recording = null;
    }
    if (disposed) return;
    if (recording) await readModel();
    await renderRecording();
  }

  /** A recorded best chosen in the picker: LATEST, or a generation's. */
  async function pick(value) {
    picked = value;
    const seq = ++pickSeq;
    let next;
    try {
      next = await api.recording(runId, value === LATEST ? LATEST : String(value));
    } catch (err) {
      if (seq === pickSeq) replay.error(`Could not read the recording of ${value === LATEST ? 'the latest best' : `generation ${value}`}: ${err.message}`);
      return;
    }
    if (seq !== pickSeq || disposed) return;
    recording = next;
    await readModel();
    await renderRecording();
  }

  async function readSource() {
    if (!fromSource || source) return;
    try {
      source = await api.sourceRecording(runId);
    } catch (err) {
      if (err.status !== 404) console.warn(`the source recording: ${err.message}`);
      return;
    }
    gait.setSource(source);
  }

  async function renderRecording() {
    await readSource();
    against.show(recording, source);
    await gait.show(run, recording, apiBands);
    await muscles.show(recording);
    showSummary();
    replay.show(recording, modelXml, newerBest());
  }

  // ---- start -------------------------------------------------------------------------------
  header.update();
  organise.update();
  organise.storage();
  if (shares) shares.render();
  await loadPlotly();
  if (!bandsCache) bandsCache = api.bands().then(bandsFromApi).catch(() => null);
  apiBands = await bandsCache;
  await loadHistory();
  showSummary();
  await loadRecording();
  if (!fmt.TERMINAL.has(run.state)) openStream();
  else header.status('closed');

  return () => {
    disposed = true;
    if (stream) stream.close();
    clearTimeout(recordingTimer);
    replay.destroy();
    optimization.purge();
    if (window.Plotly) for (const div of main.querySelectorAll('.js-plotly-plot')) window.Plotly.purge(div);
  };
}
