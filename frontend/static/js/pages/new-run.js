// The new run form (also the clone form, /new?clone=ID): validated in the browser, then by the
// server, whose 422 errors are shown beside the fields they name. Its choices, ranges and
// defaults are the API's catalogue (GET /api/catalogue), the same the server validates with.
import { api, messageFor, normalizeRun } from '../api.js';
import { catalogue, gaitOf, loadCatalogue, option, speedText } from '../catalogue.js';
import { h, replace, toast } from '../dom.js';
import * as fmt from '../format.js';
import { navigate } from '../router.js';
import { whatIfFields } from '../whatif.js';

// The step size's one-line hint, without and with a gait to start from.
const SIGMA_HINT = {
  fresh: 'The spread of the first population around the initial values.',
  warm: (v) => `Starting from a working gait: a small σ₀ (${v}) explores around it; a large one makes most offspring fall.`,
};

// The numeric fields of the form, each with the catalogue's run option of the same name.
const RANGED = ['target_speed', 'duration', 'popsize', 'generations', 'sigma0', 'seed'];
// The fields each stage of a template (or of a staged run cloned) sets for itself: not sent
// with one, since a run field given applies to every stage (a template's planar stages keep
// their body; its other stages take the preset's).
const STAGE_FIELDS = ['objective', 'duration', 'popsize', 'generations', 'sigma0', 'planar'];

export async function newRunPage(main) {
  const params = new URLSearchParams(window.location.search);
  const cloneId = params.get('clone');
  const [, source, controllers, templates] = await Promise.all([
    loadCatalogue(),
    cloneId ? api.run(cloneId).then(normalizeRun) : Promise.resolve(null),
    api.controllers().catch(() => []),
    api.templates().catch(() => []),
  ]);
  const presets = catalogue.presets;
  const DEFAULTS = {
    preset: catalogue.default_preset, objective: catalogue.default_objective, seed: '', warm_start: '', name: '',
    popsize: option('popsize').default, generations: option('generations').default, sigma0: option('sigma0').default,
  };

  const inputs = {};
  const errors = {};

  function control(name, label, el, hint) {
    el.id = el.id || `f-${name}`;
    el.name = name;
    inputs[name] = el;
    const err = h('p', { class: 'field-error', id: `${el.id}-error`, 'aria-live': 'polite' });
    errors[name] = err;
    const described = [hint ? `${el.id}-hint` : null, err.id].filter(Boolean).join(' ');
    el.setAttribute('aria-describedby', described);
    return h('div', { class: 'field', dataset: { field: name } },
      h('label', { for: el.id, text: label }),
      el,
      hint ? h('p', { class: 'hint', id: `${el.id}-hint`, text: hint }) : null,
      err);
  }

  function radios(name, legend, options) {
    const group = h('fieldset', { class: 'field radios', dataset: { field: name } }, h('legend', { text: legend }));
    const err = h('p', { class: 'field-error', id: `f-${name}-error`, 'aria-live': 'polite' });
    errors[name] = err;
    const list = [];
    for (const [value, text] of options) {
      const id = `f-${name}-${value}`;
      const input = h('input', { type: 'radio', id, name, value, aria: { describedby: err.id } });
      list.push(input);
      group.append(h('label', { class: 'radio', for: id }, input, ` ${text}`));
    }
    group.append(err);
    inputs[name] = {
      radios: list,
      get value() { const c = list.find((r) => r.checked); return c ? c.value : ''; },
      set value(v) { for (const r of list) r.checked = r.value === String(v); },
      focus() { (list.find((r) => r.checked) || list[0]).focus(); },
      addEventListener(ev, fn) { for (const r of list) r.addEventListener(ev, fn); },
      get disabled() { return list.every((r) => r.disabled); },
      set disabled(v) { for (const r of list) r.disabled = Boolean(v); },
      setCustomValidity() {},
      checkValidity() { return true; },
      setAttribute(k, v) { for (const r of list) r.setAttribute(k, v); },
      removeAttribute(k) { for (const r of list) r.removeAttribute(k); },
    };
    return group;
  }

  /** A number input with the catalogue's range of run option `name` (the target speed's is
   * its gait's, set by applySpeedRange). Any value the API takes is valid here: a float input
   * takes any step, an integer one whole numbers. */
  function ranged(name, attrs = {}) {
    const o = option(name);
    return h('input', {
      type: 'number', min: String(o.minimum), max: String(o.maximum), step: o.integer ? '1' : 'any',
      inputmode: o.integer ? 'numeric' : 'decimal', required: true, ...attrs,
    });
  }

  // A template of staged runs (GET /api/templates), or one stage with the fields below; a
  // clone of a staged run without a template keeps its source's stages ('keep:').
  const templateSelect = h('select', {},
    h('option', { value: '', text: 'None: one stage, with the fields below' }),
    templates.map((t) => h('option', { value: t.name, text: t.label, title: t.description })));
  const sourceStaged = Boolean(source && source.stages.length > 1);
  if (sourceStaged && !source.template) {
    templateSelect.append(h('option', { value: 'keep:', text: `As run #${source.id}: its ${source.stages.length} stages` }));
  }
  const presetSelect = h('select', {}, presets.map((p) => h('option', { value: p.name, text: presetLabel(p) })));
  const speed = ranged('target_speed');
  const effort = h('select', {}, catalogue.efforts.map((e) => h('option', { value: e.name, text: e.label, title: e.description })));
  const objective = h('select', {}, catalogue.objectives.map((o) => h('option', { value: o.name, text: o.label, title: o.description })));
  const durationIn = ranged('duration');
  const popsize = ranged('popsize');
  const generations = ranged('generations');
  const seed = ranged('seed', { required: false, placeholder: 'random' });
  const sigma0 = ranged('sigma0');
  // Start from: nothing (the preset's initial values), a controller of the gait library, or
  // another run's best. Values: '', 'controller:NAME', 'run:ID'.
  const warm = h('select', {}, h('option', { value: '', text: 'Nothing: the preset’s initial values' }));
  const libraryGroup = h('optgroup', { label: 'Gait library' },
    controllers.map((c) => h('option', { value: `controller:${c.name}`, text: controllerLabel(c) })));
  const runsGroup = h('optgroup', { label: 'Best of a run' });
  if (controllers.length) warm.append(libraryGroup);
  const nameIn = h('input', { type: 'text', maxlength: '200', autocomplete: 'off' });
  // The model revision: '' takes the warm start's (a library gait's or a run's), else the default.
  const modelAsStart = `As the start, else revision ${catalogue.default_model ?? 1}`;
  const modelDefault = h('option', { value: '', text: modelAsStart });
  const modelSelect = h('select', {}, modelDefault,
    (catalogue.models || []).map((m) => h('option', { value: String(m.revision), text: `${m.label}: ${m.description}` })));
  // the shortest rollout of the run as the form stands: a push must start before it
  const rollout = () => {
    if (templateSelect.value === 'keep:') return null;
    const t = templates.find((x) => x.name === templateSelect.value);
    const own = durationIn.value === '' ? null : Number(durationIn.value);
    if (!t) return own;
    const durations = t.stages.map((s) => s.duration ?? own).filter((d) => d !== null);
    return durations.length ? Math.min(...durations) : null;
  };
  const whatIf = whatIfFields({ rollout });
  const formError = h('div', { class: 'form-error', role: 'alert', id: 'form-error' });
  const submit = h('button', { type: 'submit', class: 'btn primary', text: source ? `Start clone of #${source.id}` : 'Start run' });

  const form = h('form', { class: 'panel run-form', novalidate: true, 'aria-labelledby': 'new-run-title' },
    h('h1', { id: 'new-run-title', text: source ? `Clone run #${source.id}` : 'New run' }),
    source ? h('p', { class: 'muted', text: `Starts a new run from run #${source.id}’s configuration with the changes made here.` }) : null,
    formError,
    h('fieldset', { class: 'group' }, h('legend', { text: 'Gait' }),
      control('template', 'Template', templateSelect, 'A staged run: each stage starts from the previous stage’s best.'),
      control('warm_start', 'Start from', warm, 'A controller of the gait library fills the preset and speed below (they can still be changed); or another run’s best.'),
      control('preset', 'Preset', presetSelect, 'Fills the fields below; any of them can then be changed.'),
      radios('gait', 'Gait', catalogue.gaits.map((g) => [g.name, `${g.label} (${speedText(g.target_speed.minimum)}–${speedText(g.target_speed.maximum)} m/s)`])),
      radios('planar', 'Model', [['false', '3D'], ['true', 'Planar (sagittal plane)']]),
      control('model', 'Model revision', modelSelect, 'What each revision changes is in docs/model.md; a warm start replays on its own unless another is chosen.'),
      control('target_speed', labelOf('target_speed'), speed, 'Each gait takes its own range.'),
      control('effort', 'Effort model', effort),
      control('objective', 'Objective', objective, fmt.OBJECTIVE_HELP[DEFAULTS.objective]),
      control('duration', labelOf('duration'), durationIn)),
    h('fieldset', { class: 'group' }, h('legend', { text: 'Optimizer (CMA-ES)' }),
      control('popsize', labelOf('popsize'), popsize),
      control('generations', labelOf('generations'), generations),
      control('sigma0', labelOf('sigma0'), sigma0, SIGMA_HINT.fresh),
      control('seed', labelOf('seed'), seed, 'Leave empty for a random seed; the same seed gives the same run.'),
      control('name', 'Label (optional)', nameIn)),
    whatIf.bodyGroup,
    whatIf.robustGroup,
    whatIf.worldGroup,
    h('div', { class: 'actions' }, submit, h('a', { class: 'btn', href: '/', text: 'Cancel' })));

  replace(main, form);

  // Initial values: the clone source, else the first preset, else defaults.
  const initial = { ...DEFAULTS };
  const firstPreset = presets.find((p) => p.name === DEFAULTS.preset) || presets[0];
  if (firstPreset) Object.assign(initial, fromPreset(firstPreset));
  if (source) {
    Object.assign(initial, {
      preset: source.preset, gait: source.gait, planar: source.planar, target_speed: source.targetSpeed,
      effort: source.effort, duration: source.duration, popsize: source.popsize ?? initial.popsize,
      generations: source.maxGenerations ?? initial.generations, seed: source.seed ?? '',
      sigma0: source.sigma0 ?? initial.sigma0, name: source.name ? `${source.name} (clone)` : '',
      objective: source.objective || initial.objective,
      model: source.model ?? '',
    });
  }
  setValues(initial);
  if (source) whatIf.fill(source.config);
  applySpeedRange();
  showObjectiveHelp();
  if (sourceStaged) templateSelect.value = source.template || 'keep:';
  applyTemplate(false);
  templateSelect.addEventListener('change', () => applyTemplate(true));
  const sourceWarm = source && source.warmStart ? warmValue(source.warmStart) : '';
  const wanted = params.get('controller') ? `controller:${params.get('controller')}`
    : params.get('warm_start') ? `run:${params.get('warm_start')}` : sourceWarm;
  selectWarm(wanted);

  function selectWarm(value) {
    if (!value) return;
    if (![...warm.options].some((o) => o.value === value)) {
      // a run not among the listed ones (or not yet listed): offer it as it is
      const [kind, key] = value.split(/:(.*)/s);
      if (kind === 'keep') {
        warm.append(h('option', { value, text: `As run #${source.id}: the parameter values it was given` }));
        warm.value = value;
        return;
      }
      if (kind !== 'run' && kind !== 'controller') return;
      (kind === 'run' ? runsGroup : libraryGroup).append(h('option', { value, text: kind === 'run' ? `#${key}` : key }));
      if (!libraryGroup.parentNode && kind === 'controller') warm.append(libraryGroup);
      if (!runsGroup.parentNode && kind === 'run') warm.append(runsGroup);
    }
    warm.value = value;
  }

  /** A template chosen: its stages set the per-stage fields (shown in the hint, the fields
   * disabled); `fill`: the user chose it, so its preset fills the form. */
  function applyTemplate(fill) {
    const t = templates.find((x) => x.name === templateSelect.value);
    const staged = templateSelect.value !== '';
    for (const name of STAGE_FIELDS) {
      inputs[name].disabled = staged;
      clearError(name);
    }
    const hint = document.getElementById('f-template-hint');
    // the template's model revision, unless one is chosen
    modelDefault.textContent = t && t.fields && t.fields.model ? `As the template: revision ${t.fields.model}` : modelAsStart;
    if (t) {
      if (fill) {
        const p = presets.find((x) => x.name === t.preset);
        if (p) setValues(fromPreset(p));
        applySpeedRange();
      }
      const list = t.stages.map((s) => `${s.name} (${s.generations} generations, population ${s.popsize}, σ₀ ${s.sigma0})`);
      const planar = t.stages.some((s) => s.planar) ? ' Its planar stages stay planar; the others are on the preset’s model.' : '';
      const ownEffort = t.stages.some((s) => s.effort);
      const applies = ownEffort
        ? 'The target speed and seed below apply to every stage, the effort to the stages without one of their own.'
        : 'The target speed, effort and seed below apply to every stage.';
      hint.textContent = `${t.description} Stages: ${list.join('; ')}.${planar} ${applies}`;
    } else if (staged && source) {
      hint.textContent = `The stages of run #${source.id}: ${source.stages.map((s) => s.name).join('; ')}.`;
    } else {
      hint.textContent = 'A staged run: each stage starts from the previous stage’s best.';
    }
  }

  function showObjectiveHelp() {
    const hint = document.getElementById('f-objective-hint');
    if (hint) hint.textContent = fmt.OBJECTIVE_HELP[objective.value] || '';
  }

  objective.addEventListener('change', showObjectiveHelp);

  // A library controller fills the preset it was made for and its target speed, effort and
  // objective; another run's best fills that run's preset, model, speed, effort, objective,
  // duration and population. They stay editable. Starting from a working gait, σ₀ defaults to
  // the catalogue's warm-start value (a large step makes most offspring fall).
  const sigmaDefault = option('sigma0').default;
  const sigmaWarm = option('sigma0').warm_start_default ?? sigmaDefault;
  let sigmaEdited = Boolean(source); // a clone keeps its source's σ₀
  sigma0.addEventListener('input', () => { sigmaEdited = true; });
  const sourceRuns = new Map(); // run id → normalized run, of the runs offered to start from
  warm.addEventListener('change', () => { fillFromController(); fillFromRun(); applySigmaDefault(); });
  if (params.get('controller')) { fillFromController(); applySigmaDefault(); }
  if (params.get('warm_start')) { fillFromRun(); applySigmaDefault(); }
  showSigmaHint();

  function applySigmaDefault() {
    if (!sigmaEdited) {
      sigma0.value = String(warm.value ? sigmaWarm : sigmaDefault);
      clearError('sigma0');
    }
    showSigmaHint();
  }

  function showSigmaHint() {
    const hint = document.getElementById('f-sigma0-hint');
    if (hint) hint.textContent = warm.value ? SIGMA_HINT.warm(sigmaWarm) : SIGMA_HINT.fresh;
  }

  async function fillFromRun() {
    if (!warm.value.startsWith('run:')) return;
    const chosen = warm.value;
    const id = Number(chosen.slice(4));
    let r = sourceRuns.get(id);
    if (!r) {
      try { r = normalizeRun(await api.run(id)); } catch { return; } // the server says why on submit
      sourceRuns.set(id, r);
    }
    if (warm.value !== chosen) return; // another choice was made meanwhile
    const p = presets.find((x) => x.name === r.preset);
    if (p) setValues(fromPreset(p));
    const values = {};
    for (const k of ['gait', 'planar', 'target_speed', 'effort', 'objective', 'duration', 'popsize']) {
      const v = k === 'target_speed' ? r.targetSpeed : r[k];
      if (v !== null && v !== undefined) values[k] = v;
    }
    setValues(values);
    applySpeedRange();
    showObjectiveHelp();
    for (const k of ['preset', 'gait', 'planar', 'target_speed', 'effort', 'objective', 'duration', 'popsize']) clearError(k);
  }

  function fillFromController() {
    if (!warm.value.startsWith('controller:')) return;
    const c = controllers.find((x) => `controller:${x.name}` === warm.value);
    if (!c) return;
    const p = presets.find((x) => x.name === c.preset);
    if (p) setValues(fromPreset(p));
    const values = {};
    for (const k of ['gait', 'planar', 'target_speed', 'effort', 'objective']) {
      if (c[k] !== null && c[k] !== undefined) values[k] = c[k];
    }
    setValues(values);
    applySpeedRange();
    showObjectiveHelp();
    for (const k of ['preset', 'gait', 'planar', 'target_speed', 'effort', 'objective']) clearError(k);
  }

  presetSelect.addEventListener('change', () => {
    const p = presets.find((x) => x.name === presetSelect.value);
    if (p) setValues(fromPreset(p));
    applySpeedRange();
    clearError('target_speed');
  });
  inputs.gait.addEventListener('change', () => { applySpeedRange(); validateField('target_speed'); });
  for (const [name, el] of Object.entries(inputs)) {
    // an edited value is checked again from scratch (on submit, or on change once it was wrong)
    el.addEventListener('input', () => { el.setCustomValidity(''); clearError(name); });
    el.addEventListener('change', () => { if (errors[name].textContent) validateField(name); });
  }

  // Runs with a best to warm-start from.
  api.listRuns({ sort: 'best_cost', limit: 100 }).then((data) => {
    const runs = (data.items || []).map(normalizeRun).filter((r) => r.bestCost !== null && r.bestCost !== undefined);
    const chosen = warm.value;
    for (const r of runs) {
      sourceRuns.set(r.id, r);
      if ([...runsGroup.children].some((o) => o.value === `run:${r.id}`)) continue;
      runsGroup.append(h('option', { value: `run:${r.id}`, text: `#${r.id} ${r.preset}${r.name ? ` “${r.name}”` : ''} — best cost ${fmt.cost(r.bestCost)} (${r.state})` }));
    }
    if (runsGroup.children.length && !runsGroup.parentNode) warm.append(runsGroup);
    warm.value = chosen;
  }).catch(() => {});

  function setValues(values) {
    for (const [k, v] of Object.entries(values)) {
      if (!inputs[k]) continue;
      inputs[k].value = v === null || v === undefined ? '' : String(v);
    }
  }

  function speedRange() {
    const g = gaitOf(inputs.gait.value);
    return { gait: g, lo: g.target_speed.minimum, hi: g.target_speed.maximum };
  }

  function applySpeedRange() {
    const { gait, lo, hi } = speedRange();
    speed.min = String(lo);
    speed.max = String(hi);
    const hint = document.getElementById('f-target_speed-hint');
    if (hint) hint.textContent = `${gait.label}: ${speedText(lo)}–${speedText(hi)} m/s.`;
  }

  function showError(name, message) {
    const el = errors[name];
    if (!el) return false;
    el.textContent = message;
    inputs[name].setAttribute('aria-invalid', 'true');
    el.closest('.field')?.classList.add('invalid');
    return true;
  }

  function clearError(name) {
    if (!errors[name]) return;
    errors[name].textContent = '';
    inputs[name].removeAttribute('aria-invalid');
    errors[name].closest('.field')?.classList.remove('invalid');
  }

  function validateField(name) {
    const el = inputs[name];
    if (name === 'target_speed') {
      const { gait, lo, hi } = speedRange();
      const v = Number(speed.value);
      speed.setCustomValidity(speed.value !== '' && (v < lo || v > hi)
        ? `A ${gait.name} run takes a target speed from ${speedText(lo)} to ${speedText(hi)} m/s.` : '');
    }
    const o = RANGED.includes(name) && name !== 'target_speed' ? option(name) : null;
    if (o) {
      const low = o.exclusive_minimum && el.value !== '' && Number(el.value) <= o.minimum;
      el.setCustomValidity(low ? `Must be greater than ${o.minimum}.` : '');
    }
    if (el.checkValidity()) { clearError(name); return true; }
    showError(name, el.validationMessage || 'Invalid value.');
    return false;
  }

  function body() {
    const numberOrNull = (el) => (el.value === '' ? null : Number(el.value));
    const out = {
      preset: presetSelect.value || undefined,
      gait: inputs.gait.value,
      planar: inputs.planar.value === 'true',
      target_speed: numberOrNull(speed),
      effort: effort.value,
      objective: objective.value,
      duration: numberOrNull(durationIn),
      popsize: numberOrNull(popsize),
      generations: numberOrNull(generations),
      sigma0: numberOrNull(sigma0),
    };
    if (seed.value !== '') out.seed = Number(seed.value);
    if (modelSelect.value !== '') out.model = Number(modelSelect.value);
    const [kind, key] = warm.value.split(/:(.*)/s);
    if (kind === 'run') out.warm_start = { run_id: Number(key) };
    else if (kind === 'controller') out.warm_start = { controller: key };
    else if (source && kind !== 'keep') out.warm_start = null; // a clone otherwise keeps its source's warm start
    if (nameIn.value.trim()) out.name = nameIn.value.trim();
    // a what-if body and a robust objective when given; a clone sends null for none (else it
    // keeps its source's), a new run leaves them out (a warm start's body then applies)
    const { body: whatIfBody, robust, world } = whatIf.read();
    if (whatIfBody || source) out.body = whatIfBody;
    if (robust || source) out.robust = robust;
    if (world || source) out.world = world;
    if (templateSelect.value) {
      for (const name of STAGE_FIELDS) delete out[name]; // the stages set them
      if (templateSelect.value !== 'keep:' && templateSelect.value !== source?.template) out.template = templateSelect.value;
      if (!source && kind !== 'run' && kind !== 'controller') delete out.warm_start; // the template's start
    } else if (sourceStaged) {
      out.template = null; // one stage, with these fields
      out.stages = null;
    }
    return out;
  }

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    formError.textContent = '';
    const invalid = Object.keys(inputs).filter((name) => !validateField(name));
    const whatIfInvalid = whatIf.validate();
    if (invalid.length || whatIfInvalid) {
      (invalid.length ? inputs[invalid[0]] : whatIfInvalid).focus();
      return;
    }
    submit.disabled = true;
    try {
      const run = source ? await api.clone(source.id, body()) : await api.createRun(body());
      toast(`Run #${run.id} submitted`);
      navigate(`/runs/${run.id}`);
    } catch (err) {
      submit.disabled = false;
      const fields = err.fields || {};
      // the body's, robust objective's and world's first (world.terrain.seed is not the seed)
      const whatIfShown = whatIf.showErrors(fields);
      const rest = Object.fromEntries(Object.entries(fields).filter(([k]) => !whatIfShown.placed.includes(k)));
      let first = null;
      for (const name of Object.keys(inputs)) {
        const message = messageFor(rest, name);
        if (message && showError(name, message) && !first) first = inputs[name];
      }
      first = first || whatIfShown.first;
      const unplaced = Object.entries(rest).filter(([k]) => !Object.keys(inputs).some((n) => messageFor({ [k]: 'x' }, n)));
      if (!first || unplaced.length) {
        formError.textContent = unplaced.length
          ? unplaced.map(([k, m]) => `${k}: ${m}`).join('; ')
          : `The run was not created: ${err.message}`;
      }
      if (first) first.focus();
      else formError.focus?.();
    }
  });

  return null;
}

/** A numeric field's label: the catalogue's, with its unit. */
function labelOf(name) {
  const o = option(name);
  return o.unit ? `${o.label} (${o.unit})` : o.label;
}

function fromPreset(p) {
  const out = { preset: p.name };
  for (const k of ['gait', 'target_speed', 'effort', 'duration', 'planar']) if (p[k] !== undefined) out[k] = p[k];
  return out;
}

/** The select's value for a stored warm start ({run_id} | {controller} | {values}). */
function warmValue(w) {
  if (w.controller) return `controller:${w.controller}`;
  if (w.run_id) return `run:${w.run_id}`;
  if (w.values) return 'keep:';
  return '';
}

function controllerLabel(c) {
  const parts = [`${c.gait || 'gait'}${c.planar ? ', planar' : ', 3D'}`];
  const m = c.metrics || {};
  if (m.mean_speed !== undefined) parts.push(`${fmt.num(m.mean_speed)} m/s`);
  if (c.effort && c.effort !== catalogue.default_effort) parts.push(fmt.EFFORT_LABELS[c.effort] || c.effort);
  return `${c.name} (${parts.join(', ')})`;
}

function presetLabel(p) {
  const parts = [p.name];
  if (p.gait) parts.push(`${p.gait}${p.target_speed ? ` ${p.target_speed} m/s` : ''}${p.planar ? ', planar' : ', 3D'}`);
  return parts.length > 1 ? `${parts[0]} (${parts[1]})` : parts[0];
}
