// Formatting of numbers, times and units shown across the dashboard.

export function num(value, digits = 2) {
  if (value === null || value === undefined || Number.isNaN(Number(value))) return '–';
  return Number(value).toFixed(digits);
}

/** Costs span orders of magnitude: 3 significant digits, exponent beyond 1e5. */
export function cost(value) {
  if (value === null || value === undefined || !Number.isFinite(Number(value))) return '–';
  const v = Number(value);
  if (v !== 0 && (Math.abs(v) >= 1e5 || Math.abs(v) < 1e-3)) return v.toExponential(2);
  return v.toPrecision(4).replace(/\.?0+$/, '');
}

export function withUnit(value, unit, digits = 2) {
  const text = num(value, digits);
  return text === '–' ? text : `${text} ${unit}`;
}

/** "3 min ago" from an ISO timestamp (UTC when it carries no zone). */
export function age(iso, now = Date.now()) {
  const t = parseTime(iso);
  if (t === null) return '–';
  const s = Math.max(0, Math.round((now - t) / 1000));
  if (s < 60) return `${s} s`;
  const m = Math.round(s / 60);
  if (m < 60) return `${m} min`;
  const hrs = Math.round(m / 60);
  if (hrs < 48) return `${hrs} h`;
  return `${Math.round(hrs / 24)} d`;
}

export function parseTime(iso) {
  if (!iso) return null;
  const text = /[zZ]|[+-]\d\d:?\d\d$/.test(iso) ? iso : `${iso}Z`;
  const t = Date.parse(text);
  return Number.isNaN(t) ? null : t;
}

export function dateTime(iso) {
  const t = parseTime(iso);
  return t === null ? '–' : new Date(t).toLocaleString();
}

export function duration(seconds) {
  if (seconds === null || seconds === undefined) return '–';
  const s = Number(seconds);
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  return `${m} min ${Math.round(s - 60 * m)} s`;
}

export const STATES = ['queued', 'running', 'paused', 'completed', 'cancelled', 'failed'];
export const TERMINAL = new Set(['completed', 'cancelled', 'failed']);

export function stateName(state) {
  return String(state || '').toLowerCase();
}

export const EFFORT_LABELS = {
  metabolic: 'Metabolic energy',
  activation: 'Minimum activation',
  torque: 'Minimum torque',
};

// The objectives a run can optimize (backend/presets.py OBJECTIVES), each with its one-line help.
export const OBJECTIVE_LABELS = {
  paper: 'Paper',
  bootstrap: 'Bootstrap',
  paced: 'Paced',
};
export const OBJECTIVE_HELP = {
  paper: 'The paper’s objective: effort plus speed, head stability and a heavy cost for a fall.',
  bootstrap: 'For a controller that does not walk yet: a fall costs 100 per second lost, slowness 100 per metre short.',
  paced: 'The paper’s objective plus 100 per metre short of the target speed on average; holds the speed.',
};
