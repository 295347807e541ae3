// The runs list: filter, sort, page, and refresh while the page is open.
import { api, normalizeRun } from '../api.js';
import { h, replace } from '../dom.js';
import { navigate } from '../router.js';
import { stateBadge } from '../badge.js';
import * as fmt from '../format.js';

const PAGE_SIZE = 25;
const REFRESH_MS = 3000;
const MAX_COMPARED = 8; // as GET /api/compare takes them

// Columns: label, the API's sort key (null: not sortable), cell renderer.
const COLUMNS = [
  { key: 'id', label: 'Run', sort: 'id', cell: (r) => [h('a', { href: `/runs/${r.id}`, text: `#${r.id}` }), r.name ? h('span', { class: 'muted small run-name', title: r.name, text: ` ${r.name}` }) : null, r.archived ? h('span', { class: 'tag archived', text: 'archived' }) : null, r.tags.length ? h('span', { class: 'row-tags' }, r.tags.map((t) => h('span', { class: 'tag', text: t }))) : null] },
  { key: 'state', label: 'State', sort: null, cell: (r) => stateBadge(r.state) },
  { key: 'preset', label: 'Preset', sort: null, cell: (r) => [r.preset || '–', h('span', { class: 'muted small', text: r.planar ? ' planar' : ' 3D' })] },
  { key: 'target', label: 'Target speed', sort: null, cell: (r) => fmt.withUnit(r.targetSpeed, 'm/s') },
  { key: 'generation', label: 'Generation', sort: null, cell: (r) => `${r.generation ?? 0} / ${r.maxGenerations ?? '–'}` },
  { key: 'best', label: 'Best cost', sort: 'best_cost', cell: (r) => fmt.cost(r.bestCost) },
  { key: 'speed', label: 'Speed of best', sort: 'mean_speed', cell: (r) => fmt.withUnit(r.bestSpeed, 'm/s') },
  { key: 'human', label: 'Human-likeness', sort: 'human_likeness', cell: (r) => humanScore(r) },
  { key: 'owner', label: 'Owner', sort: null, cell: (r) => r.ownerName || '–' },
  { key: 'age', label: 'Age', sort: 'created_at', cell: (r) => h('time', { datetime: r.createdAt || '', title: fmt.dateTime(r.createdAt), text: fmt.age(r.createdAt) }) },
];

export async function runsPage(main) {
  const params = new URLSearchParams(window.location.search);
  // the runs ticked for a comparison, kept over refreshes and pages, in the order ticked
  const selected = [];
  const compareBtn = h('button', { type: 'button', class: 'btn', id: 'compare-runs', disabled: true, text: 'Compare' });
  const speedBtn = h('button', { type: 'button', class: 'btn', id: 'speeds-runs', disabled: true, text: 'Against speed', title: 'The ticked runs\' best gaits on the library\'s charts against speed' });
  const compareHint = h('span', { class: 'muted small', id: 'compare-hint', 'aria-live': 'polite' });
  const selectCell = (r) => {
    const box = h('input', {
      type: 'checkbox', class: 'compare-select', value: String(r.id), aria: { label: `Compare run #${r.id}` },
    });
    box.checked = selected.includes(r.id);
    box.addEventListener('change', () => {
      const at = selected.indexOf(r.id);
      if (box.checked && at < 0) selected.push(r.id);
      if (!box.checked && at >= 0) selected.splice(at, 1);
      syncCompare();
    });
    return box;
  };
  function syncCompare() {
    const n = selected.length;
    compareBtn.disabled = n < 2 || n > MAX_COMPARED;
    compareBtn.textContent = n ? `Compare ${n} run${n === 1 ? '' : 's'}` : 'Compare';
    speedBtn.disabled = n < 1 || n > MAX_COMPARED;
    compareHint.textContent = n > MAX_COMPARED ? `At most ${MAX_COMPARED} runs can be compared.`
      : n === 1 ? 'Tick at least one more run to compare.' : '';
    for (const box of tbody.querySelectorAll('input.compare-select')) {
      const ticked = selected.includes(Number(box.value));
      if (box.checked !== ticked) box.checked = ticked;
    }
  }
  speedBtn.addEventListener('click', () => {
    if (selected.length >= 1) navigate(`/library?runs=${selected.join(',')}`);
  });
  compareBtn.addEventListener('click', () => {
    if (selected.length >= 2) navigate(`/compare?runs=${selected.join(',')}`);
  });
  const columns = [{ key: 'select', label: 'Compare', sort: null, cell: selectCell }, ...COLUMNS];
  const view = {
    state: params.get('state') || '',
    preset: params.get('preset') || '',
    owner: params.get('owner') || '',
    tag: params.get('tag') || '',
    search: params.get('search') || '',
    archived: params.get('archived') || '',
    sort: (params.get('sort') || '-created_at').replace(/^-/, ''),
    order: (params.get('sort') || '-created_at').startsWith('-') ? 'desc' : 'asc',
    offset: Number(params.get('offset') || 0),
  };

  const stateSelect = h('select', { id: 'filter-state', name: 'state' },
    h('option', { value: '', text: 'All states' }),
    fmt.STATES.map((s) => h('option', { value: s, text: s })));
  const presetSelect = h('select', { id: 'filter-preset', name: 'preset' }, h('option', { value: '', text: 'All presets' }));
  const ownerSelect = h('select', { id: 'filter-owner', name: 'owner' },
    h('option', { value: '', text: 'Everyone' }),
    h('option', { value: 'me', text: 'Mine' }));
  const SORTS = [
    ['-created_at', 'Newest first'], ['created_at', 'Oldest first'], ['best_cost', 'Best cost, lowest first'],
    ['-best_cost', 'Best cost, highest first'], ['-updated_at', 'Recently updated'], ['-id', 'Run number, descending'], ['id', 'Run number, ascending'],
    ['name', 'Name, A to Z'],
    ['-human_likeness', 'Human-likeness, highest first'], ['human_likeness', 'Human-likeness, lowest first'],
    ['-mean_speed', 'Speed of best, fastest first'], ['mean_speed', 'Speed of best, slowest first'],
    ['cost_of_transport', 'Cost of transport, lowest first'], ['-cost_of_transport', 'Cost of transport, highest first'],
    ['-stride_length', 'Stride length, longest first'], ['-stride_frequency', 'Stride frequency, highest first'],
    ['peak_grf', 'Peak vertical GRF, lowest first'], ['-cadence', 'Cadence, highest first'],
    ['-knee_in_band', 'Knee in the human band, most first'], ['-evaluations', 'Evaluations, most first'],
  ];
  const tagInput = h('input', { type: 'text', id: 'filter-tag', name: 'tag', placeholder: 'e.g. effort-study', autocomplete: 'off', value: view.tag });
  const searchInput = h('input', { type: 'search', id: 'filter-search', name: 'search', placeholder: 'name or notes', autocomplete: 'off', value: view.search });
  const archivedSelect = h('select', { id: 'filter-archived', name: 'archived' },
    h('option', { value: '', text: 'Hide archived' }),
    h('option', { value: 'include', text: 'Show archived too' }),
    h('option', { value: 'only', text: 'Archived only' }));
  archivedSelect.value = view.archived;
  const sortSelect = h('select', { id: 'filter-sort', name: 'sort' }, SORTS.map(([v, t]) => h('option', { value: v, text: t })));
  stateSelect.value = view.state;
  ownerSelect.value = view.owner;

  // the live region says what changed (a run's new state, runs added or gone), nothing else
  const status = h('p', { class: 'muted small', 'aria-live': 'polite', id: 'runs-status' });
  const updated = h('p', { class: 'muted small', id: 'runs-updated' });
  const thead = h('thead');
  const tbody = h('tbody');
  const table = h('table', { class: 'runs-table', id: 'runs-table' },
    h('caption', { class: 'visually-hidden', text: 'Optimization runs' }), thead, tbody);
  const prev = h('button', { type: 'button', class: 'btn small', text: 'Previous' });
  const next = h('button', { type: 'button', class: 'btn small', text: 'Next' });
  const pageInfo = h('span', { class: 'muted small' });

  replace(main,
    h('section', { class: 'page-head' },
      h('h1', { text: 'Runs' }),
      h('div', { class: 'page-actions' }, compareHint, speedBtn, compareBtn,
        h('a', { class: 'btn primary', href: '/new', 'data-nav': true, text: 'New run' }))),
    h('form', { class: 'filters', role: 'search', 'aria-label': 'Filter runs', on: { submit: (e) => e.preventDefault() } },
      field('filter-state', 'State', stateSelect),
      field('filter-preset', 'Preset', presetSelect),
      field('filter-owner', 'Owner', ownerSelect),
      field('filter-tag', 'Tag', tagInput),
      field('filter-search', 'Search', searchInput),
      field('filter-archived', 'Archived', archivedSelect),
      field('filter-sort', 'Sort', sortSelect)),
    h('div', { class: 'table-wrap' }, table),
    h('div', { class: 'pager' }, prev, pageInfo, next, updated, status));

  api.presets().then((presets) => {
    for (const p of presetList(presets)) presetSelect.append(h('option', { value: p.name, text: p.name }));
    presetSelect.value = view.preset;
  }).catch(() => {});

  let timer = null;
  let inflight = null;
  let disposed = false;
  let userQuery = true; // the next answer follows a change of the query: redrawn, not announced

  function renderHead() {
    sortSelect.value = sortParam();
    replace(thead, h('tr', {}, columns.map((c) => {
      if (!c.sort) return h('th', { scope: 'col', text: c.label });
      const active = view.sort === c.sort;
      const th = h('th', { scope: 'col', aria: { sort: active ? (view.order === 'asc' ? 'ascending' : 'descending') : 'none' } });
      const btn = h('button', {
        type: 'button', class: 'sort-btn', text: c.label,
        aria: { label: `Sort by ${c.label}` },
        on: {
          click: () => {
            if (view.sort === c.sort) view.order = view.order === 'asc' ? 'desc' : 'asc';
            else { view.sort = c.sort; view.order = c.sort === 'best_cost' ? 'asc' : 'desc'; }
            view.offset = 0;
            update(true);
          },
        },
      }, h('span', { class: 'sort-mark', 'aria-hidden': 'true', text: active ? (view.order === 'asc' ? '▲' : '▼') : '' }));
      th.append(btn);
      return th;
    })));
  }

  function syncUrl() {
    const q = new URLSearchParams();
    for (const k of ['state', 'preset', 'owner', 'tag', 'search', 'archived']) if (view[k]) q.set(k, view[k]);
    const sort = sortParam();
    if (sort !== '-created_at') q.set('sort', sort);
    if (view.offset) q.set('offset', String(view.offset));
    const text = q.toString();
    window.history.replaceState({}, '', text ? `/?${text}` : '/');
  }

  function sortParam() {
    return `${view.order === 'desc' ? '-' : ''}${view.sort}`;
  }

  async function load() {
    if (inflight) inflight.abort();
    const ctl = new AbortController();
    inflight = ctl;
    const query = {
      state: view.state ? view.state.toUpperCase() : '', preset: view.preset, owner: view.owner,
      tag: view.tag.split(/[\s,]+/).filter(Boolean), search: view.search, archived: view.archived || '',
      sort: sortParam(), limit: PAGE_SIZE, offset: view.offset,
    };
    const data = await api.listRuns(query);
    if (ctl.signal.aborted || disposed) return;
    const items = (Array.isArray(data) ? data : data.items || data.runs || []).map(normalizeRun);
    const total = Array.isArray(data) ? items.length : (data.total ?? items.length);
    const changes = syncRows(items, userQuery);
    userQuery = false;
    const first = total ? view.offset + 1 : 0;
    const last = view.offset + items.length;
    const info = `${first}–${last} of ${total}`;
    if (pageInfo.textContent !== info) pageInfo.textContent = info;
    prev.disabled = view.offset <= 0;
    next.disabled = last >= total;
    updated.textContent = `Updated ${new Date().toLocaleTimeString()}`;
    if (changes.length) status.textContent = changes.join(' ');
  }

  /**
   * Brings the table to `items` in place: a row per run, kept from one refresh to the next (so
   * focus stays where it is); a cell is rewritten only when its text changed, rows move only
   * when the order changed. Returns what a screen reader should hear (nothing after a new
   * query the user asked for, which redraws what they asked to see).
   */
  function syncRows(items, quiet) {
    const said = [];
    const old = new Map([...tbody.querySelectorAll('tr[data-run-id]')].map((tr) => [tr.dataset.runId, tr]));
    tbody.querySelector('tr.empty-row')?.remove();
    const wanted = [];
    for (const r of items) {
      const key = String(r.id);
      let tr = old.get(key);
      if (!tr) {
        tr = h('tr', { dataset: { runId: r.id, state: r.state } },
          columns.map((c) => h('td', { dataset: { label: c.label, col: c.key } }, h('span', { class: 'cell' }, c.cell(r)))));
        if (!quiet && old.size) said.push(`Run #${r.id} added.`);
      } else {
        old.delete(key);
        if (tr.dataset.state !== r.state) {
          if (!quiet) said.push(`Run #${r.id} is ${r.state}.`);
          tr.dataset.state = r.state;
        }
        columns.forEach((c, i) => {
          const fresh = h('span', { class: 'cell' }, c.cell(r));
          const cell = tr.cells[i].firstElementChild;
          if (c.key === 'select') return; // the user's tick, kept (syncCompare keeps it true)
          if (c.key === 'age') { // a minute older every minute: the text only, never announced
            const time = cell.querySelector('time');
            const now = fresh.querySelector('time');
            if (time && now && time.textContent !== now.textContent) time.textContent = now.textContent;
            return;
          }
          if (!cell || cell.innerHTML !== fresh.innerHTML) tr.cells[i].replaceChildren(fresh);
        });
      }
      wanted.push(tr);
    }
    for (const [id, tr] of old) { tr.remove(); if (!quiet) said.push(`Run #${id} is no longer listed.`); }
    const current = [...tbody.children];
    if (current.length !== wanted.length || wanted.some((tr, i) => current[i] !== tr)) {
      wanted.forEach((tr, i) => { if (tbody.children[i] !== tr) tbody.insertBefore(tr, tbody.children[i] || null); });
    }
    if (!items.length) {
      tbody.append(h('tr', { class: 'empty-row' }, h('td', { colspan: columns.length, class: 'empty', text: 'No runs match these filters.' })));
    }
    return said;
  }

  async function update(userAction = false) {
    if (userAction) { renderHead(); syncUrl(); userQuery = true; }
    try {
      await load();
    } catch (err) {
      if (err.name !== 'AbortError') status.textContent = `Could not load the runs: ${err.message}`;
    }
  }

  for (const [sel, key] of [[stateSelect, 'state'], [presetSelect, 'preset'], [ownerSelect, 'owner'], [archivedSelect, 'archived']]) {
    sel.addEventListener('change', () => { view[key] = sel.value; view.offset = 0; update(true); });
  }
  // typed filters apply once the typing pauses
  const typing = {};
  for (const [input, key] of [[tagInput, 'tag'], [searchInput, 'search']]) {
    input.addEventListener('input', () => {
      clearTimeout(typing[key]);
      typing[key] = setTimeout(() => { view[key] = input.value.trim(); view.offset = 0; update(true); }, 300);
    });
  }
  sortSelect.addEventListener('change', () => {
    view.sort = sortSelect.value.replace(/^-/, '');
    view.order = sortSelect.value.startsWith('-') ? 'desc' : 'asc';
    view.offset = 0;
    update(true);
  });
  prev.addEventListener('click', () => { view.offset = Math.max(0, view.offset - PAGE_SIZE); update(true); });
  next.addEventListener('click', () => { view.offset += PAGE_SIZE; update(true); });

  renderHead();
  await update();
  timer = setInterval(() => { if (!document.hidden) update(); }, REFRESH_MS);
  return () => { disposed = true; clearInterval(timer); Object.values(typing).forEach(clearTimeout); if (inflight) inflight.abort(); };
}

/** The best gait's human-likeness score (0–100), once its recording brought it. */
function humanScore(r) {
  const score = r.bestMetrics && r.bestMetrics.human ? r.bestMetrics.human.score : null;
  return Number.isFinite(score) ? String(Math.round(score)) : '–';
}

function field(id, label, control) {
  return h('div', { class: 'field inline' }, h('label', { for: id, text: label }), control);
}

/** Presets as a list of {name, ...}, whether the API answers a list or a mapping. */
export function presetList(presets) {
  if (Array.isArray(presets)) return presets.map((p) => (typeof p === 'string' ? { name: p } : p));
  if (presets && Array.isArray(presets.items)) return presetList(presets.items);
  if (presets && typeof presets === 'object') return Object.entries(presets).map(([name, p]) => ({ name, ...(p || {}) }));
  return [];
}
