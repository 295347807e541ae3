// The new-run form's what-if body, robust objective and world (a run's `body`, `robust` and
// `world`): fields built from the catalogue's ranges, labels and defaults (GET /api/catalogue:
// body, robust, world), read into the request, checked in the browser against those ranges, and
// the API's 422 messages shown beside the field they name ("body.strength.SOL",
// "robust.mix.slope_deg", "world.pushes.0.time").
import { catalogue } from './catalogue.js';
import { h, replace } from './dom.js';

const withUnit = (label, unit) => (unit && unit !== 'fraction' && unit !== 'SD' ? `${label} (${unit})` : label);
const numberText = (v) => (v === null || v === undefined ? '' : String(v));

/**
 * The three fieldsets and what the form needs of them: {bodyGroup, robustGroup, worldGroup,
 * read(), fill(config), validate(), showErrors(fields), clearErrors()}. `rollout()`: the
 * shortest rollout of the run as the form stands (s), or null when unknown; a push must start
 * before it.
 */
export function whatIfFields({ rollout = () => null } = {}) {
  const bodyCat = catalogue.body;
  const robustCat = catalogue.robust;
  const worldCat = catalogue.world;
  /** API path → {focus: element, error: p, inputs: [elements], check: () => message|''} */
  const fields = new Map();

  function errorLine(id) {
    return h('p', { class: 'field-error', id: `${id}-error`, 'aria-live': 'polite' });
  }

  function register(path, inputs, error, check = () => '', wrapper = null) {
    const entry = { path, focus: inputs[0], error, inputs, check, wrapper };
    fields.set(path, entry);
    for (const el of inputs) {
      el.addEventListener('input', () => clearEntry(entry));
      el.addEventListener('change', () => { if (error.textContent) validateEntry(entry); });
    }
    return entry;
  }

  function showEntry(entry, message) {
    entry.error.textContent = message;
    for (const el of entry.inputs) el.setAttribute('aria-invalid', 'true');
    entry.wrapper?.classList.add('invalid');
  }

  function clearEntry(entry) {
    entry.error.textContent = '';
    for (const el of entry.inputs) el.removeAttribute('aria-invalid');
    entry.wrapper?.classList.remove('invalid');
  }

  /** The browser's own check of each input's limits, then the entry's own rule. */
  function validateEntry(entry) {
    if (entry.inputs.some((el) => el.disabled || el.closest('[hidden]'))) { clearEntry(entry); return true; }
    const bad = entry.inputs.find((el) => el.willValidate && !el.checkValidity());
    const message = bad ? bad.validationMessage || 'Invalid value.' : entry.check();
    if (message) { showEntry(entry, message); return false; }
    clearEntry(entry);
    return true;
  }

  /** A number input with a range of the catalogue; `describe`: the ids it is described by. */
  function numberInput(id, range, attrs = {}) {
    return h('input', {
      type: 'number', id, min: String(range.minimum), max: String(range.maximum),
      step: range.integer ? '1' : 'any', inputmode: range.integer ? 'numeric' : 'decimal', ...attrs,
    });
  }

  /** One labelled number field of the catalogue (`spec`), under API path `path`. */
  function numberField(path, spec, hint, attrs = {}) {
    const id = `f-${path.replace(/\./g, '-')}`;
    const input = numberInput(id, spec, attrs);
    const error = errorLine(id);
    input.name = path;
    input.setAttribute('aria-describedby', [hint ? `${id}-hint` : null, error.id].filter(Boolean).join(' '));
    const wrapper = h('div', { class: 'field', dataset: { field: path } },
      h('label', { for: id, text: withUnit(spec.label, spec.unit) }),
      input,
      hint ? h('p', { class: 'hint', id: `${id}-hint`, text: hint }) : null,
      error);
    register(path, [input], error, () => '', wrapper);
    return { wrapper, input };
  }

  const range = (spec) => `${spec.minimum}–${spec.maximum}${spec.unit && spec.unit !== 'fraction' && spec.unit !== 'SD' ? ` ${spec.unit}` : ''}`;

  // ---- the body ----------------------------------------------------------------------------
  const bodyInputs = {};
  const bodyFields = bodyCat.fields.map((spec) => {
    const f = numberField(`body.${spec.name}`, spec, `${range(spec)}; empty: the preset’s.`, { placeholder: 'unchanged' });
    bodyInputs[spec.name] = f.input;
    return f.wrapper;
  });

  const strengthList = h('ul', { class: 'strength-list', id: 'strength-list' });
  const addStrength = h('button', { type: 'button', class: 'btn small', id: 'add-strength', text: 'Add a strength factor' });
  const strengthRows = [];
  let rowCount = 0;

  function strengthName(row) {
    return `${row.name.value}${row.side.value}`;
  }

  function addStrengthRow(name = '', factor = '') {
    rowCount += 1;
    const n = rowCount;
    const id = `f-strength-${n}`;
    const nameSelect = h('select', { id: `${id}-name`, name: `strength-${n}-name` },
      h('optgroup', { label: 'Muscles' }, bodyCat.muscles.map((m) => h('option', { value: m.name, text: `${m.name} (${m.label})` }))),
      h('optgroup', { label: 'Groups' }, bodyCat.groups.map((g) => h('option', { value: g.name, text: `${g.label} (${g.muscles.join(', ')})` }))));
    const side = h('select', { id: `${id}-side`, name: `strength-${n}-side` },
      h('option', { value: '', text: 'both legs' }),
      bodyCat.sides.map((s) => h('option', { value: s.name, text: `${s.label} leg` })));
    const factorIn = numberInput(`${id}-factor`, bodyCat.strength, { name: `strength-${n}-factor`, required: true, placeholder: '1 = unchanged' });
    const error = errorLine(id);
    const remove = h('button', { type: 'button', class: 'btn small', text: 'Remove', aria: { label: `Remove strength factor ${n}` } });
    const item = h('li', { class: 'strength-row', dataset: { row: String(n) } },
      h('div', { class: 'field inline' }, h('label', { for: nameSelect.id, text: 'Muscle or group' }), nameSelect),
      h('div', { class: 'field inline' }, h('label', { for: side.id, text: 'Leg' }), side),
      h('div', { class: 'field inline' }, h('label', { for: factorIn.id, text: `Factor (${bodyCat.strength.minimum}–${bodyCat.strength.maximum})` }), factorIn),
      remove, error);
    for (const el of [nameSelect, side, factorIn]) el.setAttribute('aria-describedby', `strength-hint ${error.id}`);
    const row = { n, name: nameSelect, side, factor: factorIn, item, error };
    if (name) {
      const suffix = bodyCat.sides.find((s) => name.endsWith(s.name));
      nameSelect.value = suffix ? name.slice(0, -suffix.name.length) : name;
      side.value = suffix ? suffix.name : '';
    }
    factorIn.value = numberText(factor);
    row.entry = register(`strength#${n}`, [factorIn, nameSelect, side], error, () => {
      const twice = strengthRows.filter((r) => strengthName(r) === strengthName(row));
      return twice.length > 1 ? `${strengthName(row)} is given twice.` : '';
    }, item);
    remove.addEventListener('click', () => {
      strengthRows.splice(strengthRows.indexOf(row), 1);
      fields.delete(`strength#${n}`);
      item.remove();
      addStrength.focus();
    });
    strengthRows.push(row);
    strengthList.append(item);
    return row;
  }

  addStrength.addEventListener('click', () => addStrengthRow().name.focus());

  const bodyGroup = h('fieldset', { class: 'group whatif', id: 'body-fields' },
    h('legend', { text: 'Body (what-if)' }),
    h('p', { class: 'hint wide', id: 'body-hint', text: 'A changed body the run optimizes under. Empty fields keep the preset’s body; a run started from a controller made on a changed body keeps that body unless a field is given here.' }),
    ...bodyFields,
    h('fieldset', { class: 'strength wide', dataset: { field: 'body.strength' } },
      h('legend', { text: 'Strength factors' }),
      h('p', { class: 'hint', id: 'strength-hint', text: `A factor on a muscle’s or group’s force, ${bodyCat.strength.minimum}–${bodyCat.strength.maximum} (0.8: 20 % weaker); factors multiply.` }),
      strengthList, addStrength));

  // ---- the robust objective ------------------------------------------------------------------
  const robustOn = h('input', { type: 'checkbox', id: 'f-robust', name: 'robust' });
  const robustBox = h('div', { class: 'robust-fields', id: 'robust-fields', hidden: true });
  const k = numberField('robust.k', robustCat.k, `${range(robustCat.k)} rollouts; world 0 is unperturbed unless unticked below.`, { required: true });
  const quantile = numberField('robust.quantile', robustCat.quantile, `${range(robustCat.quantile)}; empty: the mean (0.9: the cost of the worst tenth).`, { placeholder: 'mean' });
  const nominal = h('input', { type: 'checkbox', id: 'f-robust-nominal', name: 'robust.nominal', checked: robustCat.nominal_default });
  const stratified = h('input', { type: 'checkbox', id: 'f-robust-stratified', name: 'robust.stratified', 'aria-describedby': 'f-robust-stratified-hint' });
  const mixInputs = {};
  const mixFields = robustCat.mix.map((spec) => {
    const path = `robust.mix.${spec.name}`;
    const id = `f-${path.replace(/\./g, '-')}`;
    const defaultText = spec.default === null ? 'empty: the middle half of the rollout'
      : Array.isArray(spec.default) ? (spec.default.length ? `empty: ${spec.default.join('–')}` : 'empty: the run’s own')
        : `empty: ${spec.default}`;
    if (spec.shape === 'pair') {
      const lo = numberInput(`${id}-0`, spec, { name: `${path}.0` });
      const hi = numberInput(`${id}-1`, spec, { name: `${path}.1` });
      const error = errorLine(id);
      for (const el of [lo, hi]) el.setAttribute('aria-describedby', `${id}-hint ${error.id}`);
      const wrapper = h('fieldset', { class: 'field pair', dataset: { field: path } },
        h('legend', { text: withUnit(spec.label, spec.unit) }),
        h('div', { class: 'pair-inputs' },
          h('label', { for: lo.id, text: 'from' }), lo, h('label', { for: hi.id, text: 'to' }), hi),
        h('p', { class: 'hint', id: `${id}-hint`, text: `${range(spec)}; ${defaultText}.` }), error);
      register(path, [lo, hi], error, () => {
        if ((lo.value === '') !== (hi.value === '')) return 'Give both ends, or neither.';
        if (lo.value !== '' && Number(lo.value) > Number(hi.value)) return 'The first value is above the second.';
        return '';
      }, wrapper);
      mixInputs[spec.name] = { read: () => (lo.value === '' ? undefined : [Number(lo.value), Number(hi.value)]), fill: (v) => { lo.value = numberText(v?.[0]); hi.value = numberText(v?.[1]); } };
      return wrapper;
    }
    if (spec.shape === 'list') {
      const input = h('input', { type: 'text', id, name: path, inputmode: 'decimal', autocomplete: 'off', placeholder: 'e.g. 0.001, 0.0005' });
      const error = errorLine(id);
      input.setAttribute('aria-describedby', `${id}-hint ${error.id}`);
      const parse = () => input.value.split(/[,\s]+/).filter(Boolean).map(Number);
      const wrapper = h('div', { class: 'field', dataset: { field: path } },
        h('label', { for: id, text: withUnit(spec.label, spec.unit) }), input,
        h('p', { class: 'hint', id: `${id}-hint`, text: `Each ${range(spec)}, separated by commas; ${defaultText}.` }), error);
      register(path, [input], error, () => {
        const bad = parse().find((v) => !Number.isFinite(v) || v < spec.minimum || v > spec.maximum);
        return bad === undefined ? '' : `Each time step must be a number from ${spec.minimum} to ${spec.maximum}.`;
      }, wrapper);
      mixInputs[spec.name] = { read: () => (input.value.trim() ? parse() : undefined), fill: (v) => { input.value = (v || []).join(', '); } };
      return wrapper;
    }
    const f = numberField(path, spec, `${range(spec)}; ${defaultText}.`);
    mixInputs[spec.name] = { read: () => (f.input.value === '' ? undefined : Number(f.input.value)), fill: (v) => { f.input.value = numberText(v); } };
    return f.wrapper;
  });
  const directions = robustCat.push_directions.map((d) => h('input', {
    type: 'checkbox', id: `f-robust-mix-push_directions-${d}`, name: 'robust.mix.push_directions', value: d,
    checked: robustCat.push_directions_default.includes(d),
  }));
  const directionsError = errorLine('f-robust-mix-push_directions');
  const directionsBox = h('fieldset', { class: 'field radios', dataset: { field: 'robust.mix.push_directions' } },
    h('legend', { text: 'Push directions' }),
    directions.map((el) => h('label', { class: 'radio', for: el.id }, el, ` ${el.value}`)),
    directionsError);
  for (const el of directions) el.setAttribute('aria-describedby', directionsError.id);
  register('robust.mix.push_directions', directions, directionsError,
    () => (directions.some((el) => el.checked) ? '' : 'Choose at least one direction.'), directionsBox);

  replace(robustBox, k.wrapper, quantile.wrapper,
    h('div', { class: 'field' }, h('label', { class: 'radio', for: nominal.id }, nominal, ' World 0 unperturbed (the nominal rollout)')),
    h('div', { class: 'field' }, h('label', { class: 'radio', for: stratified.id }, stratified, ' Stratified draws'),
      h('p', { class: 'hint', id: 'f-robust-stratified-hint', text: 'Slope, push force and mass: one world in each equal part of the range, not K independent draws.' })),
    ...mixFields, directionsBox);
  robustOn.addEventListener('change', () => {
    robustBox.hidden = !robustOn.checked;
    if (!robustOn.checked) for (const entry of fields.values()) if (entry.path.startsWith('robust.')) clearEntry(entry);
  });
  const robustGroup = h('fieldset', { class: 'group whatif', id: 'robust-group' },
    h('legend', { text: 'Robust objective' }),
    h('div', { class: 'field wide' },
      h('label', { class: 'radio', for: robustOn.id }, robustOn, ' Judge each candidate on K perturbed rollouts'),
      h('p', { class: 'hint', text: 'Common to a generation, fresh each generation; the cost is their mean or a quantile.' })),
    robustBox);

  // ---- the world ------------------------------------------------------------------------------
  const pushCat = worldCat.push;
  const FORCE_AXES = { heading: ['forward', 'left', 'up'], world: ['x', 'y', 'z'] };
  const pushList = h('ul', { class: 'strength-list push-list', id: 'push-list' });
  const addPush = h('button', { type: 'button', class: 'btn small', id: 'add-push', text: 'Add a push' });
  const pushListError = errorLine('f-world-pushes');
  const pushRows = [];
  let pushCount = 0;

  /** One labelled number input of a push row, with its own error line. */
  function pushNumber(id, spec, label, attrs = {}) {
    const input = numberInput(id, spec, { required: true, ...attrs });
    const error = errorLine(id);
    input.setAttribute('aria-describedby', `push-hint ${error.id}`);
    const labelEl = h('label', { for: id, text: label });
    const wrapper = h('div', { class: 'field inline' }, labelEl, input, error);
    return { input, error, wrapper, labelEl };
  }

  function updatePushLimit() {
    addPush.disabled = pushRows.length >= pushCat.max_pushes;
  }

  function addPushRow(push = {}) {
    pushCount += 1;
    const n = pushCount;
    const id = `f-push-${n}`;
    const time = pushNumber(`${id}-time`, pushCat.time, withUnit(pushCat.time.label, pushCat.time.unit), { placeholder: 's' });
    const duration = pushNumber(`${id}-duration`, pushCat.duration, withUnit(pushCat.duration.label, pushCat.duration.unit), { placeholder: '0.1' });
    const force = [0, 1, 2].map((i) => pushNumber(`${id}-force-${i}`, pushCat.force, '', { required: false, placeholder: '0' }));
    const forceError = errorLine(`${id}-force`);
    for (const f of force) {
      f.error.remove(); // one line for the vector
      f.input.setAttribute('aria-describedby', `push-hint ${forceError.id}`);
    }
    const body = h('select', { id: `${id}-body`, name: `push-${n}-body` },
      pushCat.bodies.map((b) => h('option', { value: b, text: b.replace(/_/g, ' ') })));
    const frame = h('select', { id: `${id}-frame`, name: `push-${n}-frame` },
      pushCat.frames.map((f) => h('option', { value: f.name, text: f.label })));
    const bodyError = errorLine(`${id}-body`);
    const frameError = errorLine(`${id}-frame`);
    body.setAttribute('aria-describedby', bodyError.id);
    frame.setAttribute('aria-describedby', frameError.id);
    const labelForces = () => {
      FORCE_AXES[frame.value].forEach((axis, i) => { force[i].labelEl.textContent = `Force ${axis} (${pushCat.force.unit})`; });
    };
    const remove = h('button', { type: 'button', class: 'btn small', text: 'Remove', aria: { label: `Remove push ${n}` } });
    const forceBox = h('div', { class: 'push-force' }, force.map((f) => f.wrapper), forceError);
    const item = h('li', { class: 'strength-row push-row', dataset: { row: String(n) } },
      h('fieldset', { class: 'push' },
        h('legend', { text: `Push ${n}` }),
        time.wrapper, duration.wrapper, forceBox,
        h('div', { class: 'field inline' }, h('label', { for: body.id, text: 'Body' }), body, bodyError),
        h('div', { class: 'field inline' }, h('label', { for: frame.id, text: 'Frame' }), frame, frameError),
        remove));
    time.input.value = numberText(push.time);
    duration.input.value = numberText(push.duration);
    force.forEach((f, i) => { f.input.value = numberText(push.force?.[i]); });
    body.value = push.body || pushCat.default_body;
    frame.value = push.frame || pushCat.default_frame;
    labelForces();
    frame.addEventListener('change', labelForces);
    const row = { n, time, duration, force, body, frame, item, entries: {} };
    row.entries.time = register(`push#${n}.time`, [time.input], time.error, () => {
      const end = rollout();
      return end !== null && time.input.value !== '' && Number(time.input.value) >= end
        ? `Starts at or after the end of the rollout (${end} s).` : '';
    }, time.wrapper);
    row.entries.duration = register(`push#${n}.duration`, [duration.input], duration.error, () => (
      duration.input.value !== '' && Number(duration.input.value) <= 0 ? 'A push must last longer than 0 s.' : ''), duration.wrapper);
    row.entries.force = register(`push#${n}.force`, force.map((f) => f.input), forceError, () => {
      const magnitude = Math.hypot(...force.map((f) => Number(f.input.value || 0)));
      return magnitude > pushCat.max_force_n ? `At most ${pushCat.max_force_n} N in all (this one: ${Math.round(magnitude)} N).` : '';
    }, forceBox);
    row.entries.body = register(`push#${n}.body`, [body], bodyError);
    row.entries.frame = register(`push#${n}.frame`, [frame], frameError);
    remove.addEventListener('click', () => {
      pushRows.splice(pushRows.indexOf(row), 1);
      for (const sub of Object.keys(row.entries)) fields.delete(`push#${n}.${sub}`);
      item.remove();
      updatePushLimit();
      addPush.focus();
    });
    pushRows.push(row);
    pushList.append(item);
    updatePushLimit();
    return row;
  }

  addPush.addEventListener('click', () => addPushRow().time.input.focus());
  register('world.pushes', [addPush], pushListError);

  const worldSpec = Object.fromEntries(worldCat.fields.map((f) => [f.name, f]));
  const terrainSpec = Object.fromEntries(worldCat.terrain.map((f) => [f.name, f]));
  const worldHints = {
    slope_deg: `${range(worldSpec.slope_deg)}; empty: level. The floor stays level and gravity tilts.`,
    slope_start_m: `${range(worldSpec.slope_start_m)}; empty: the slope from the start. Level ground first, then the slope over ${worldCat.slope_transition_m ?? 2} m.`,
    sensor_noise: `${range(worldSpec.sensor_noise)}; on the delayed feedback signals; empty: none.`,
    motor_noise: `${range(worldSpec.motor_noise)}; on the excitations; empty: none.`,
    noise_seed: 'Empty: 0. The same seed gives the same noise.',
  };
  const worldInputs = {};
  const worldNumberFields = worldCat.fields.map((spec) => {
    const f = numberField(`world.${spec.name}`, spec, worldHints[spec.name] || range(spec), { placeholder: spec.name === 'noise_seed' ? '0' : 'none' });
    worldInputs[spec.name] = f.input;
    return f.wrapper;
  });
  const roughness = numberField('world.terrain.roughness', terrainSpec.roughness, `${range(terrainSpec.roughness)}; empty: the flat floor.`, { placeholder: 'flat' });
  const terrainSeed = numberField('world.terrain.seed', terrainSpec.seed, 'Empty: 0. The same seed gives the same ground.', { placeholder: '0' });
  const worldGroup = h('fieldset', { class: 'group whatif', id: 'world-group' },
    h('legend', { text: 'World' }),
    h('p', { class: 'hint wide', id: 'world-hint', text: 'The world every stage of the run is optimized and recorded in. Empty fields leave the level, unpushed floor without noise.' }),
    h('fieldset', { class: 'strength wide', dataset: { field: 'world.pushes' } },
      h('legend', { text: 'Pushes' }),
      h('p', { class: 'hint', id: 'push-hint', text: `A force on a body’s centre of mass from its start for its duration; at most ${pushCat.max_force_n} N, starting before the rollout ends.` }),
      pushList, addPush, pushListError),
    worldNumberFields[0], roughness.wrapper, terrainSeed.wrapper, ...worldNumberFields.slice(1));

  function readWorld() {
    const world = {};
    const pushes = pushRows.map((row) => ({
      time: row.time.input.value === '' ? null : Number(row.time.input.value),
      duration: row.duration.input.value === '' ? null : Number(row.duration.input.value),
      force: row.force.map((f) => Number(f.input.value || 0)),
      body: row.body.value,
      frame: row.frame.value,
    }));
    if (pushes.length) world.pushes = pushes;
    for (const [name, el] of Object.entries(worldInputs)) if (el.value !== '') world[name] = Number(el.value);
    if (roughness.input.value !== '') {
      world.terrain = { roughness: Number(roughness.input.value) };
      if (terrainSeed.input.value !== '') world.terrain.seed = Number(terrainSeed.input.value);
    }
    return Object.keys(world).length ? world : null;
  }

  function fillWorld(world) {
    for (const row of [...pushRows]) {
      row.item.remove();
      for (const sub of Object.keys(row.entries)) fields.delete(`push#${row.n}.${sub}`);
    }
    pushRows.length = 0;
    for (const push of world?.pushes || []) addPushRow(push);
    updatePushLimit();
    for (const [name, el] of Object.entries(worldInputs)) el.value = numberText(world?.[name]);
    roughness.input.value = numberText(world?.terrain?.roughness);
    terrainSeed.input.value = numberText(world?.terrain?.seed);
  }

  // ---- reading, filling, errors -------------------------------------------------------------
  function read() {
    const body = {};
    for (const [name, el] of Object.entries(bodyInputs)) if (el.value !== '') body[name] = Number(el.value);
    if (strengthRows.length) {
      body.strength = {};
      for (const row of strengthRows) if (row.factor.value !== '') body.strength[strengthName(row)] = Number(row.factor.value);
    }
    let robust = null;
    if (robustOn.checked) {
      robust = { k: k.input.value === '' ? null : Number(k.input.value), nominal: nominal.checked };
      if (quantile.input.value !== '') robust.quantile = Number(quantile.input.value);
      if (stratified.checked) robust.stratified = true;
      const mix = {};
      for (const [name, f] of Object.entries(mixInputs)) {
        const v = f.read();
        if (v !== undefined) mix[name] = v;
      }
      const chosen = directions.filter((el) => el.checked).map((el) => el.value);
      if (chosen.join() !== robustCat.push_directions_default.join()) mix.push_directions = chosen;
      if (Object.keys(mix).length) robust.mix = mix;
    }
    return { body: Object.keys(body).length ? body : null, robust, world: readWorld() };
  }

  /** A stored run's body, robust objective and world (a clone's source). */
  function fill(config) {
    fillWorld(config.world);
    const body = config.body || {};
    for (const [name, el] of Object.entries(bodyInputs)) el.value = numberText(body[name]);
    for (const row of [...strengthRows]) row.item.remove();
    strengthRows.length = 0;
    for (const [name, factor] of Object.entries(body.strength || {})) addStrengthRow(name, factor);
    const robust = config.robust;
    robustOn.checked = Boolean(robust);
    robustBox.hidden = !robust;
    if (!robust) return;
    k.input.value = numberText(robust.k);
    quantile.input.value = numberText(robust.quantile);
    nominal.checked = robust.nominal !== false;
    stratified.checked = robust.stratified === true;
    const mix = robust.mix || {};
    for (const [name, f] of Object.entries(mixInputs)) f.fill(mix[name]);
    const chosen = mix.push_directions || robustCat.push_directions_default;
    for (const el of directions) el.checked = chosen.includes(el.value);
  }

  /** The first field that is not valid (its error shown), or null. */
  function validate() {
    let first = null;
    for (const entry of fields.values()) if (!validateEntry(entry) && !first) first = entry.focus;
    return first;
  }

  /** The entry an API field names: its path, or a strength factor's row by the name it sends. */
  function entryFor(path) {
    if (fields.has(path)) return fields.get(path);
    const m = /^body\.strength\.(.+)$/.exec(path);
    if (m) {
      const row = strengthRows.find((r) => strengthName(r) === m[1]);
      if (row) return row.entry;
    }
    // a push by its place in the list the form sent ("world.pushes.0.force.1": its force)
    const p = /^world\.pushes\.(\d+)(?:\.(\w+))?/.exec(path);
    if (p) {
      const row = pushRows[Number(p[1])];
      if (row) return row.entries[p[2]] || row.entries.time;
    }
    return null;
  }

  /** Shows the API's messages beside the fields they name; returns {placed: [paths], first}. */
  function showErrors(apiFields) {
    const placed = [];
    let first = null;
    for (const [path, message] of Object.entries(apiFields)) {
      const entry = entryFor(path);
      if (!entry) continue;
      showEntry(entry, message);
      placed.push(path);
      if (!first) first = entry.focus;
    }
    return { placed, first };
  }

  function clearErrors() { for (const entry of fields.values()) clearEntry(entry); }

  return { bodyGroup, robustGroup, worldGroup, read, fill, validate, showErrors, clearErrors };
}
