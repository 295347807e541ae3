// What a run can be, as the API serves it (GET /api/catalogue, from the catalogue package the
// API validates with): the presets, the gaits with the target speeds each takes, the effort
// models and objectives with their one-line descriptions, every numeric run option with its
// range and default, and the run states. It is loaded once, before the first page is drawn, and
// the dashboard keeps no copy of its own: the tables below are filled from it in place.
import { request } from './api.js';

export const catalogue = {
  presets: [],
  default_preset: null,
  gaits: [],
  efforts: [],
  default_effort: null,
  objectives: [],
  default_objective: null,
  run_options: {},
  run_states: [],
  terminal_states: [],
};

/** {name: label} of the effort models and objectives, {name: description} of the objectives. */
export const EFFORT_LABELS = {};
export const OBJECTIVE_LABELS = {};
export const OBJECTIVE_HELP = {};
/** The run states, lower case as the pages show them, and those a run never leaves. */
export const STATES = [];
export const TERMINAL = new Set();

let loading = null;

/** The catalogue (fetched on the first call; a failed fetch is tried again on the next). */
export function loadCatalogue() {
  if (!loading) {
    loading = request('/catalogue').then(fill).catch((err) => {
      loading = null;
      throw err;
    });
  }
  return loading;
}

function fill(data) {
  Object.assign(catalogue, data);
  for (const table of [EFFORT_LABELS, OBJECTIVE_LABELS, OBJECTIVE_HELP]) {
    for (const key of Object.keys(table)) delete table[key];
  }
  for (const e of catalogue.efforts) EFFORT_LABELS[e.name] = e.label;
  for (const o of catalogue.objectives) {
    OBJECTIVE_LABELS[o.name] = o.label;
    OBJECTIVE_HELP[o.name] = o.description;
  }
  STATES.splice(0, STATES.length, ...catalogue.run_states.map((s) => s.toLowerCase()));
  TERMINAL.clear();
  for (const s of catalogue.terminal_states) TERMINAL.add(s.toLowerCase());
  return catalogue;
}

/** The gait of that name ({name, label, description, target_speed: {minimum, maximum}}). */
export function gaitOf(name) {
  return catalogue.gaits.find((g) => g.name === name) || catalogue.gaits[0] || null;
}

/** The range and default of a numeric run option ({minimum, maximum, integer, default, …}). */
export function option(name) {
  return catalogue.run_options[name] || null;
}

/** A speed as the form writes it: 1.0, 1.75, 2.0. */
export function speedText(value) {
  const v = Number(value);
  return Number.isInteger(v) ? v.toFixed(1) : String(v);
}
