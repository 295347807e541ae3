// The run page (and the read-only share page): live cost curves, gait plots against human bands,
// summary, replay, and for the owner the actions on the run.
import { ApiError, api, normalizeGeneration, normalizeRun, session } from '../api.js';
import { bandsFromApi, bandsFromCsv } from '../bands.js';
import { h, replace, saveBlob, toast } from '../dom.js';
import * as fmt from '../format.js';
import { CostPlots } from '../plots/cost.js';
import { renderActivations, renderGaitPlots, renderMetabolic } from '../plots/gait.js';
import { Replay } from '../replay.js';
import { navigate } from '../router.js';
import { RunStream } from '../stream.js';
import { renderSummary } from '../summary.js';
import { stateBadge } from './runs.js';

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
    if (!session.me) session.me = await api.me().catch(() => null);
  }
  const me = readOnly ? null : session.me;
  const isOwner = Boolean(me && (me.is_admin || me.id === run.ownerId));
  document.title = `Run #${run.id}${readOnly ? ' (shared)' : ''} · gaitlab`;

  // ---- skeleton of the page ----------------------------------------------------------------
  const badgeSlot = h('span', { class: 'badge-slot', id: 'run-state' });
  const liveDot = h('span', { class: 'live-status', id: 'live-status', 'aria-live': 'polite' });
  const progress = h('progress', { id: 'run-progress', max: '1', value: '0', aria: { label: 'Generations done' } });
  const progressText = h('span', { class: 'small', id: 'run-progress-text' });
  const bestText = h('span', { class: 'small', id: 'run-best' });
  const meta = h('dl', { class: 'meta' });
  const errorLine = h('p', { class: 'run-error', role: 'alert' });

  const costDiv = h('div', { class: 'plot cost-plot', id: 'cost-plot', role: 'img', aria: { label: 'Cost per generation, log scale' } });
  const sigmaDiv = h('div', { class: 'plot sigma-plot', id: 'sigma-plot', role: 'img', aria: { label: 'CMA-ES step size per generation' } });
  const historyNote = h('p', { class: 'muted small', id: 'history-note' });
  const summaryBox = h('div', { id: 'summary' });
  const gaitGrid = h('div', { class: 'gait-grid', id: 'gait-plots' });
  const gaitNote = h('p', { class: 'muted small', id: 'gait-note' });
  const actDiv = h('div', { class: 'plot', id: 'activation-plot', role: 'img', aria: { label: 'Muscle activations over the gait cycle' } });
  const metDiv = h('div', { class: 'plot', id: 'metabolic-plot', role: 'img', aria: { label: 'Metabolic power per muscle' } });
  const replayBox = h('div', { class: 'replay', id: 'replay', tabindex: '0', aria: { label: 'Replay of the best gait; space plays or pauses' } });
  const recordingNote = h('p', { class: 'muted small', id: 'recording-note' });

  const bandFile = h('input', { type: 'file', id: 'band-file', accept: '.csv,text/csv' });
  const bandReset = h('button', { type: 'button', class: 'btn small', text: 'Use the shipped walking bands', hidden: true });
  const bandError = h('p', { class: 'field-error', id: 'band-file-error', 'aria-live': 'polite' });
  bandFile.setAttribute('aria-describedby', 'band-file-hint band-file-error');

  const actions = readOnly ? null : h('div', { class: 'toolbar', role: 'toolbar', 'aria-label': 'Run actions', id: 'run-actions' });
  const sharePanel = isOwner ? h('section', { class: 'panel share-panel', id: 'share-panel', 'aria-labelledby': 'share-title' }) : null;

  replace(main,
    h('section', { class: 'run-head panel' },
      h('div', { class: 'run-title' },
        h('h1', {}, `Run #${run.id}`, run.name ? h('span', { class: 'run-name', text: ` ${run.name}` }) : null),
        badgeSlot, liveDot),
      h('div', { class: 'progress-line' }, progress, progressText, bestText),
      errorLine,
      meta,
      readOnly ? h('p', { class: 'muted small', text: 'Shared read-only view.' }) : null,
      actions),
    sharePanel,
    h('div', { class: 'run-grid' },
      h('section', { class: 'panel cost-panel', 'aria-labelledby': 'cost-title' },
        h('h2', { id: 'cost-title', text: 'Optimization' }), costDiv, sigmaDiv, historyNote),
      h('section', { class: 'panel summary-panel', 'aria-labelledby': 'summary-title' },
        h('h2', { id: 'summary-title', text: 'Summary of the best gait' }), summaryBox)),
    h('section', { class: 'panel replay-panel', 'aria-labelledby': 'replay-title' },
      h('h2', { id: 'replay-title', text: 'Replay of the best gait' }), replayBox, recordingNote),
    h('section', { class: 'panel', 'aria-labelledby': 'gait-title' },
      h('h2', { id: 'gait-title', text: 'Gait of the best over the gait cycle' }),
      h('div', { class: 'band-loader' },
        h('label', { for: 'band-file', text: 'Human band file (CSV)' }), bandFile, bandReset,
        h('p', { class: 'hint', id: 'band-file-hint', text: 'Columns as in data/reference/walking_normative_bands.csv: gait_cycle_percent, then NAME_min, NAME_mean, NAME_max. Use one for running, for which no band is shipped.' }),
        bandError),
      gaitNote, gaitGrid),
    h('section', { class: 'panel', 'aria-labelledby': 'muscle-title' },
      h('h2', { id: 'muscle-title', text: 'Muscles' }), actDiv, metDiv));

  // ---- state of the page -----------------------------------------------------------------
  let gens = [];
  let appended = 0;
  let bestGen = null;
  let recording = null;
  let modelXml = null;
  let modelTried = false;
  let apiBands = null;
  let userBands = null;
  let stream = null;
  let disposed = false;
  let pending = [];
  let flushScheduled = false;
  let flushing = Promise.resolve();
  let recordingTimer = null;
  const costPlots = new CostPlots(costDiv, sigmaDiv);
  const replay = new Replay(replayBox);

  // ---- header ------------------------------------------------------------------------------
  function renderHeader() {
    replace(badgeSlot, stateBadge(run.state));
    const max = run.maxGenerations || 0;
    progress.max = String(Math.max(1, max));
    progress.value = String(Math.min(run.generation || 0, Math.max(1, max)));
    progressText.textContent = `generation ${run.generation ?? 0} of ${max || '–'}`;
    bestText.textContent = run.bestCost !== null && run.bestCost !== undefined
      ? `best cost ${fmt.cost(run.bestCost)}${run.bestGeneration !== null && run.bestGeneration !== undefined ? ` (generation ${run.bestGeneration})` : ''}` : 'no cost yet';
    errorLine.textContent = run.error ? `Error: ${run.error}` : '';
    const items = [
      ['Preset', run.preset || '–'],
      ['Gait', `${run.gait}, ${run.planar ? 'planar' : '3D'}`],
      ['Target speed', fmt.withUnit(run.targetSpeed, 'm/s')],
      ['Effort model', fmt.EFFORT_LABELS[run.effort] || run.effort || '–'],
      ['Objective', fmt.OBJECTIVE_LABELS[run.objective] || run.objective || '–'],
      ['Warm start', warmStartText(run.warmStart, readOnly)],
      ['Duration', fmt.withUnit(run.duration, 's', 1)],
      ['Population', run.popsize ?? '–'],
      ['Seed', run.seed ?? '–'],
      ['Owner', run.ownerName || '–'],
      ['Created', fmt.dateTime(run.createdAt)],
    ];
    if (run.stopReason) items.push(['Stopped by', run.stopReason]);
    if (run.parentId) items.push(['Cloned from', readOnly ? `#${run.parentId}` : h('a', { href: `/runs/${run.parentId}`, text: `#${run.parentId}` })]);
    if (run.codeVersion) items.push(['Code', run.codeVersion]);
    replace(meta, items.map(([k, v]) => h('div', {}, h('dt', { text: k }), h('dd', {}, v))));
    if (actions) renderActions();
  }

  function actionButton(name, label, enabled, onClick, extra = {}) {
    return h('button', { type: 'button', class: ['btn', extra.primary ? 'primary' : '', extra.danger ? 'danger' : ''], dataset: { action: name }, disabled: !enabled, text: label, on: { click: onClick } });
  }

  function renderActions() {
    const s = run.state;
    const list = [];
    if (isOwner) {
      list.push(
        actionButton('pause', 'Pause', s === 'running', () => act('pause')),
        actionButton('resume', 'Resume', s === 'paused', () => act('resume'), { primary: true }),
        actionButton('cancel', 'Cancel', !fmt.TERMINAL.has(s), () => {
          if (window.confirm(`Cancel run #${run.id}? It cannot be resumed afterwards.`)) act('cancel');
        }, { danger: true }));
    }
    list.push(
      actionButton('clone', 'Clone…', true, () => navigate(`/new?clone=${run.id}`)),
      actionButton('download-best', 'Download parameters', run.bestCost !== null && run.bestCost !== undefined, () => download('best')),
      actionButton('download-csv', 'Download CSV', true, () => download('csv')),
      actionButton('download-json', 'Download JSON', true, () => download('json')));
    replace(actions, list);
  }

  async function act(name) {
    try {
      run = normalizeRun(await api.action(runId, name));
      renderHeader();
      toast(`Run #${run.id}: ${run.state}`);
      if (!fmt.TERMINAL.has(run.state) && (!stream || stream.closed)) openStream();
    } catch (err) {
      toast(err instanceof ApiError ? err.message : String(err), 'error');
    }
  }

  async function download(kind) {
    try {
      const res = kind === 'best' ? await api.bestParams(runId) : await api.exportHistory(runId, kind);
      const disposition = res.headers.get('content-disposition') || '';
      const m = disposition.match(/filename="?([^";]+)"?/);
      const fallback = kind === 'best' ? `run-${run.id}-best.json` : `run-${run.id}-generations.${kind}`;
      saveBlob(await res.blob(), m ? m[1] : fallback);
    } catch (err) {
      toast(`Download failed: ${err.message}`, 'error');
    }
  }

  // ---- sharing -----------------------------------------------------------------------------
  async function renderShares(created = null) {
    if (!sharePanel) return;
    const label = h('input', { type: 'text', id: 'share-label', maxlength: '200', placeholder: 'e.g. for Ana' });
    const createBtn = h('button', { type: 'button', class: 'btn', id: 'create-share', text: 'Create share link' });
    const list = h('ul', { class: 'share-list', id: 'share-list' });
    replace(sharePanel,
      h('h2', { id: 'share-title', text: 'Share links' }),
      h('p', { class: 'muted small', text: 'A share link shows this run read-only to anyone who has it, without an account. Revoking it stops it at once.' }),
      created ? createdShare(created) : null,
      h('div', { class: 'share-create' },
        h('label', { for: 'share-label', text: 'Label' }), label, createBtn),
      list);
    createBtn.addEventListener('click', async () => {
      createBtn.disabled = true;
      try {
        const share = await api.createShare(runId, label.value.trim());
        await renderShares(share);
        document.getElementById('share-url')?.focus();
      } catch (err) {
        toast(`Could not create the link: ${err.message}`, 'error');
        createBtn.disabled = false;
      }
    });
    let shares = [];
    try { shares = await api.shares(runId); } catch (err) { list.append(h('li', { class: 'muted', text: err.message })); }
    if (!shares.length) list.append(h('li', { class: 'muted small', text: 'No share links yet.' }));
    for (const s of shares) {
      const revoked = Boolean(s.revoked_at);
      list.append(h('li', { dataset: { shareId: s.id, revoked: String(revoked) } },
        h('span', { text: s.label || `link ${s.id}` }),
        h('span', { class: 'muted small', text: ` created ${fmt.dateTime(s.created_at)}${revoked ? `, revoked ${fmt.dateTime(s.revoked_at)}` : ''}` }),
        revoked ? null : h('button', {
          type: 'button', class: 'btn small danger', text: 'Revoke', dataset: { action: 'revoke' },
          aria: { label: `Revoke share link ${s.label || s.id}` },
          on: {
            click: async () => {
              try { await api.revokeShare(s.id); toast('Share link revoked'); renderShares(); } catch (err) { toast(err.message, 'error'); }
            },
          },
        })));
    }
  }

  function createdShare(share) {
    const url = new URL(share.url || `/share/${share.token}`, window.location.origin).toString();
    const input = h('input', { type: 'text', readonly: true, id: 'share-url', value: url, class: 'share-url' });
    const copy = h('button', {
      type: 'button', class: 'btn small', text: 'Copy',
      on: {
        click: async () => {
          try { await navigator.clipboard.writeText(url); toast('Link copied'); } catch { input.select(); toast('Select the link and copy it'); }
        },
      },
    });
    return h('div', { class: 'share-created', role: 'status' },
      h('label', { for: 'share-url', text: 'New link (shown once):' }), input, copy);
  }

  // ---- history and live generations --------------------------------------------------------
  function trackBest(list) {
    for (const g of list) if (Number.isFinite(g.best) && (!bestGen || g.best < bestGen.best)) bestGen = g;
  }

  async function loadHistory() {
    const res = await api.generations(runId, { max_points: HISTORY_POINTS });
    gens = (res.items || []).map(normalizeGeneration);
    appended = 0;
    trackBest(gens);
    await costPlots.render(gens);
    historyNote.textContent = res.downsampled
      ? `${res.total} generations, ${gens.length} drawn (downsampled, keeping the first, the last and the best).`
      : `${gens.length} generation${gens.length === 1 ? '' : 's'}.`;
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
      const ok = await costPlots.extend(batch);
      if (!ok) await costPlots.render(gens);
      historyNote.textContent = `${run.generation} generations; live.`;
    }
    renderHeader();
    if (!recording) renderSummaryBox();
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
        if (data.stop_reason) run.stopReason = data.stop_reason;
        if (data.error) run.error = data.error;
        renderHeader();
        try { run = normalizeRun(await api.run(runId)); renderHeader(); } catch { /* keep what the event said */ }
        if (fmt.TERMINAL.has(run.state)) awaitFinalRecording();
      },
      onRecording: () => scheduleRecording(),
      onStatus: (s) => {
        liveDot.textContent = { connecting: 'connecting…', live: '● live', reconnecting: 'reconnecting…', closed: '' }[s] ?? s;
        liveDot.dataset.status = s;
      },
    }, { lastIndex });
    stream.start();
  }

  // ---- recording: gait plots, summary, replay ----------------------------------------------
  function scheduleRecording() {
    clearTimeout(recordingTimer);
    recordingTimer = setTimeout(loadRecording, 300);
  }

  async function loadRecording() {
    try {
      recording = await api.recording(runId, 'latest');
    } catch (err) {
      if (err.status !== 404) recordingNote.textContent = `Could not read the recording: ${err.message}`;
      recording = null;
    }
    if (disposed) return;
    if (recording && !modelTried) {
      modelTried = true;
      try { modelXml = await api.model(runId); } catch { modelXml = null; }
    }
    await renderRecording();
  }

  // The best's last recording is made when the run ends, after the stream has closed: look for
  // it a few times.
  async function awaitFinalRecording() {
    for (let attempt = 0; attempt < 10 && !disposed; attempt += 1) {
      if (recording && run.bestGeneration !== null && recording.generation >= run.bestGeneration) return;
      await new Promise((resolve) => { setTimeout(resolve, 3000); });
      if (disposed) return;
      let latest = null;
      try { latest = await api.recording(runId, 'latest'); } catch { latest = null; }
      if (disposed || !latest) continue;
      if (!recording || latest.generation !== recording.generation) {
        recording = latest;
        if (!modelTried) {
          modelTried = true;
          try { modelXml = await api.model(runId); } catch { modelXml = null; }
        }
        await renderRecording();
      }
    }
  }

  function currentBands() {
    if (userBands) return userBands;
    return run.gait === 'walk' ? apiBands : null;
  }

  async function renderRecording() {
    const cycle = recording ? recording.gait_cycle : null;
    const bands = currentBands();
    // Strides per leg ({left: {strides}, right: {strides}}), or one count for both.
    const strides = !cycle ? null : cycle.strides ?? Math.max(
      (cycle.left && cycle.left.strides) || 0, (cycle.right && cycle.right.strides) || 0);
    const notes = [];
    if (!recording) notes.push('No recording of the best gait yet: it is made when the best improves.');
    else if (!cycle || strides === 0) notes.push('The recorded best gait has no complete stride yet; the human bands are shown alone.');
    else notes.push(`Simulation: mean over ${strides ?? 'the'} complete stride${strides === 1 ? '' : 's'} of the best of generation ${recording.generation} (cost ${fmt.cost(recording.cost)}).`);
    if (!bands) notes.push('No human band for running is shipped: load a band file to compare.');
    else notes.push(`Bands: ${bands.source}.`);
    gaitNote.textContent = notes.join(' ');
    await renderGaitPlots(gaitGrid, cycle && strides !== 0 ? cycle : null, bands, { planar: run.planar });
    const usable = cycle && strides !== 0 ? cycle : null;
    const traj = recording ? recording.trajectories : null;
    await renderActivations(actDiv, usable, usable ? null : traj);
    await renderMetabolic(metDiv, usable, usable ? null : traj);
    renderSummaryBox();
    if (recording && recording.trajectories) {
      replay.load(recording.trajectories, modelXml);
      recordingNote.textContent = `Best of generation ${recording.generation}, cost ${fmt.cost(recording.cost)}.`;
    } else {
      replay.load(null, null);
    }
  }

  function renderSummaryBox() {
    if (recording && recording.metrics) {
      renderSummary(summaryBox, recording.metrics, { gait: run.gait, targetSpeed: run.targetSpeed, source: `Best gait (generation ${recording.generation}, cost ${fmt.cost(recording.cost)})` });
    } else if (bestGen) {
      renderSummary(summaryBox, bestGen.metrics, { gait: run.gait, targetSpeed: run.targetSpeed, source: `Best so far (generation ${bestGen.index}, cost ${fmt.cost(bestGen.best)})` });
    } else {
      renderSummary(summaryBox, null, {});
    }
  }

  bandFile.addEventListener('change', async () => {
    bandError.textContent = '';
    const file = bandFile.files && bandFile.files[0];
    if (!file) return;
    try {
      userBands = bandsFromCsv(await file.text(), file.name);
      bandReset.hidden = false;
      bandFile.removeAttribute('aria-invalid');
    } catch (err) {
      bandError.textContent = err.message;
      bandFile.setAttribute('aria-invalid', 'true');
      return;
    }
    await renderRecording();
  });
  bandReset.addEventListener('click', async () => {
    userBands = null;
    bandFile.value = '';
    bandReset.hidden = true;
    await renderRecording();
  });

  // ---- start -------------------------------------------------------------------------------
  renderHeader();
  if (sharePanel) renderShares();
  if (!bandsCache) bandsCache = api.bands().then(bandsFromApi).catch(() => null);
  apiBands = await bandsCache;
  await loadHistory();
  renderSummaryBox();
  await loadRecording();
  if (!fmt.TERMINAL.has(run.state)) openStream();
  else liveDot.textContent = '';

  return () => {
    disposed = true;
    if (stream) stream.close();
    clearTimeout(recordingTimer);
    replay.destroy();
    costPlots.purge();
    if (window.Plotly) for (const div of main.querySelectorAll('.js-plotly-plot')) window.Plotly.purge(div);
  };
}

/** How a run's warm start reads on its page: a library controller, a run's best, or values. */
function warmStartText(warm, readOnly) {
  if (!warm) return 'none (the preset’s initial values)';
  if (warm.controller) return `gait library: ${warm.controller}`;
  if (warm.run_id) {
    return readOnly ? `best of run #${warm.run_id}`
      : h('span', {}, 'best of run ', h('a', { href: `/runs/${warm.run_id}`, text: `#${warm.run_id}` }));
  }
  if (warm.values) return `given values (${Object.keys(warm.values).length} parameters)`;
  return '–';
}
