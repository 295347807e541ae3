// The REST API client: one place that knows URLs, credentials and error bodies.

const TOKEN_KEY = 'gaitlab.token';

/** The credential of this page: an API token (dashboard) or a share token (share page). */
export const auth = {
  token: safeGet(TOKEN_KEY),
  share: null,
};

function safeGet(key) {
  try { return localStorage.getItem(key); } catch { return null; }
}

/** The signed-in user ({id, name, is_admin}) once /api/me answered. */
export const session = { me: null };

export function setToken(token) {
  auth.token = token || null;
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token);
    else localStorage.removeItem(TOKEN_KEY);
  } catch { /* storage disabled: the token lives for this page only */ }
}

/**
 * Takes `?token=` from the address once and removes it from the address bar. It signs the
 * browser in only when nobody is signed in: a link must not silently replace the account that
 * is (that would be a login forgery). Returns {adopted, pending}: `pending` is a different token
 * than the stored one, for the page to offer a switch that the user confirms.
 */
export function adoptTokenFromUrl() {
  const url = new URL(window.location.href);
  const token = url.searchParams.get('token');
  if (!token) return { adopted: false, pending: null };
  url.searchParams.delete('token');
  window.history.replaceState(window.history.state, '', url.pathname + url.search + url.hash);
  if (auth.token && auth.token !== token) return { adopted: false, pending: token };
  setToken(token);
  return { adopted: true, pending: null };
}

export class ApiError extends Error {
  constructor(status, body, fallback) {
    super(errorMessage(body) || fallback || `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }

  /** {field: message} from a 422 body: FastAPI's detail list or {errors: [{field, message}]}. */
  get fields() {
    return fieldErrors(this.body);
  }
}

export function fieldErrors(body) {
  const out = {};
  if (!body || typeof body !== 'object') return out;
  const add = (field, message) => {
    if (!field) return;
    out[field] = out[field] ? `${out[field]}; ${message}` : message;
  };
  const list = Array.isArray(body.errors) ? body.errors
    : Array.isArray(body.detail) ? body.detail : [];
  for (const err of list) {
    if (!err || typeof err !== 'object') continue;
    const message = err.reason || err.message || err.msg || 'invalid';
    let field = err.field;
    if (!field && Array.isArray(err.loc)) {
      field = err.loc.filter((p) => p !== 'body' && p !== 'query').join('.');
    }
    // a reason that starts with a path inside its field names that one ("body" with
    // "body.strength.SOL: 0.0 is outside [0.01, 5.0]" is body.strength.SOL)
    const inner = field && typeof message === 'string' ? /^([A-Za-z_][\w.]*): (.*)$/s.exec(message) : null;
    if (inner && inner[1].startsWith(`${field}.`)) add(inner[1], inner[2]);
    else add(field, message);
  }
  return out;
}

/** The message for a form field named `name` among {dotted.field: message}. */
export function messageFor(fields, name) {
  if (fields[name]) return fields[name];
  for (const [key, message] of Object.entries(fields)) {
    const parts = key.split('.');
    if (parts[0] === name || parts[parts.length - 1] === name) return message;
  }
  return null;
}

function errorMessage(body) {
  if (!body) return '';
  if (typeof body === 'string') return body.slice(0, 300);
  if (typeof body.detail === 'string') return body.detail;
  if (typeof body.message === 'string') return body.message;
  if (body.detail && typeof body.detail.message === 'string') return body.detail.message;
  const fields = fieldErrors(body);
  const keys = Object.keys(fields);
  if (keys.length) return keys.map((k) => `${k}: ${fields[k]}`).join('; ');
  return '';
}

function credential() {
  return auth.share || auth.token;
}

/** The page's credential as request headers (never as a query parameter). */
export function authHeaders() {
  const cred = credential();
  return cred ? { Authorization: `Bearer ${cred}` } : {};
}

export function buildUrl(path, query) {
  const url = new URL(path.startsWith('/api') ? path : `/api${path}`, window.location.origin);
  for (const [key, value] of Object.entries(query || {})) {
    if (value === null || value === undefined || value === '') continue;
    if (Array.isArray(value)) for (const item of value) url.searchParams.append(key, String(item));
    else url.searchParams.set(key, String(value));
  }
  return url;
}

/** fetch + JSON with the page's credential; throws ApiError on a non-2xx answer. */
export async function request(path, { method = 'GET', body, query, raw = false, signal } = {}) {
  const headers = { Accept: raw ? '*/*' : 'application/json', ...authHeaders() };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const res = await fetch(buildUrl(path, query), {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
    signal,
  });
  if (!res.ok) {
    let data = null;
    const text = await res.text();
    try { data = JSON.parse(text); } catch { data = text; }
    throw new ApiError(res.status, data, `${res.status} ${res.statusText}`);
  }
  if (raw) return res;
  if (res.status === 204) return null;
  const type = res.headers.get('content-type') || '';
  return type.includes('json') ? res.json() : res.text();
}

// ---- endpoints -----------------------------------------------------------------------------

const enc = encodeURIComponent;

export const api = {
  me: () => request('/me'),
  presets: () => request('/presets').then((d) => (Array.isArray(d) ? d : d.items || [])),
  bands: () => request('/reference/bands'),
  controllers: () => request('/controllers').then((d) => (Array.isArray(d) ? d : d.items || [])),
  templates: () => request('/templates').then((d) => d.items || []),
  listRuns: (query) => request('/runs', { query }),
  compare: (runs, query = {}) => request('/compare', { query: { ...query, runs } }),
  speeds: (runs) => request('/speeds', { query: runs ? { runs } : {} }),
  opensim: (id, format, generation) => request(`/runs/${enc(id)}/export.${enc(format)}`, { raw: true, query: generation === undefined || generation === null ? {} : { generation } }),
  createRun: (body) => request('/runs', { method: 'POST', body }),
  run: (id) => request(`/runs/${enc(id)}`),
  shareRun: (token) => request(`/share/${enc(token)}`),
  action: (id, name) => request(`/runs/${enc(id)}/${name}`, { method: 'POST' }),
  clone: (id, changes) => request(`/runs/${enc(id)}/clone`, { method: 'POST', body: changes }),
  generations: (id, query) => request(`/runs/${enc(id)}/generations`, { query }),
  recordings: (id) => request(`/runs/${enc(id)}/recordings`).then((d) => d.items || []),
  recording: (id, which = 'latest') => request(`/runs/${enc(id)}/recordings/${enc(which)}`),
  sourceRecording: (id) => request(`/runs/${enc(id)}/source/recording`),
  model: (id) => request(`/runs/${enc(id)}/model`, { raw: true }).then((r) => r.text()),
  bestParams: (id) => request(`/runs/${enc(id)}/best`, { raw: true }),
  exportHistory: (id, format) => request(`/runs/${enc(id)}/export`, { raw: true, query: { format } }),
  shares: (id) => request(`/runs/${enc(id)}/shares`).then((d) => (Array.isArray(d) ? d : d.items || [])),
  createShare: (id, label) => request(`/runs/${enc(id)}/shares`, { method: 'POST', body: label ? { label } : {} }),
  revokeShare: (shareId) => request(`/shares/${enc(shareId)}`, { method: 'DELETE' }),
  updateRun: (id, changes) => request(`/runs/${enc(id)}`, { method: 'PATCH', body: changes }),
  deleteRun: (id) => request(`/runs/${enc(id)}`, { method: 'DELETE' }),
  storage: (id) => request(`/runs/${enc(id)}/storage`),
};

// ---- shapes ---------------------------------------------------------------------------------

/**
 * The API's Run (docs/api.md, RunOut in backend/runs/schemas.py) in the page's names; it maps
 * the documented fields only, and guesses none.
 */
export function normalizeRun(run) {
  const { sim, config, progress, owner } = run;
  return {
    id: run.id,
    name: run.name,
    state: run.state.toLowerCase(),
    preset: run.preset,
    gait: sim.gait,
    planar: sim.planar,
    targetSpeed: sim.target_speed,
    effort: sim.effort,
    duration: sim.duration,
    objective: sim.objective,
    warmStart: config.warm_start ?? null,
    model: config.model ?? 1,
    body: config.body ?? null,
    robust: config.robust ?? null,
    world: config.world ?? null,
    popsize: config.popsize,
    sigma0: config.sigma0,
    maxGenerations: progress.max_generations,
    seed: run.seed,
    generation: progress.generation,
    evaluations: progress.evaluations,
    bestCost: run.best_cost,
    bestGeneration: run.best_generation,
    bestMetrics: run.best_metrics,
    bestSpeed: run.best_metrics ? run.best_metrics.mean_speed ?? null : null,
    ownerId: owner.id,
    ownerName: owner.name,
    createdAt: run.created_at,
    startedAt: run.started_at,
    finishedAt: run.finished_at,
    updatedAt: run.updated_at,
    stopReason: run.stop_reason,
    error: run.error,
    parentId: run.parent_id,
    codeVersion: run.code_version,
    hasModel: run.has_model,
    allowedActions: run.allowed_actions,
    stage: run.stage ?? 0,
    stages: (run.stages || []).map((s) => ({ index: s.index, name: s.name, planar: Boolean(s.planar), firstGeneration: s.first_generation })),
    template: config.template ?? null,
    tags: run.tags || [],
    notes: run.notes || '',
    notesHtml: run.notes_html || '',
    archived: Boolean(run.archived),
    config,
  };
}

/** The actions a run offers its viewer (RunOut.allowed_actions): may('pause'), … */
export function may(run, action) {
  return Array.isArray(run.allowedActions) && run.allowedActions.includes(action);
}

/** One shape for a generation row. */
export function normalizeGeneration(g) {
  return {
    index: g.index,
    best: g.best_cost,
    median: g.median_cost,
    worst: g.worst_cost,
    breakdown: g.best_breakdown || {},
    metrics: g.best_metrics || {},
    sigma: g.sigma,
    wallTime: g.wall_time_s,
    worker: g.worker,
    runBest: g.run_best_cost,
    stage: g.stage ?? 0,
  };
}
