// Formatting of numbers, times and units shown across the dashboard.

// The labels and states are the API's catalogue (catalogue.js fills them before a page is drawn).
export { EFFORT_LABELS, OBJECTIVE_HELP, OBJECTIVE_LABELS, STATES, TERMINAL } from './catalogue.js';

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

export function stateName(state) {
  return String(state || '').toLowerCase();
}

