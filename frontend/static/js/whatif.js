// The new-run form's what-if body and robust objective (a run's `body` and `robust`): fields
// built from the catalogue's ranges, labels and defaults (GET /api/catalogue: body, robust),
// read into the request, checked in the browser against those ranges, and the API's 422
// messages shown beside the field they name ("body.strength.SOL", "robust.mix.slope_deg").
import { catalogue } from './catalogue.js';
import { h, replace } from './dom.js';

const withUnit = (label, unit) => (unit && unit !== 'fraction' && unit !== 'SD' ? `${label} (${unit})` : label);
const numberText = (v) => (v === null || v === undefined ? '' : String(v));

/**
 * The two fieldsets and what the form needs of them:
 * {bodyGroup, robustGroup, read(), fill(config), validate(), showErrors(fields), clearErrors()}.
 */
export function whatIfFields() {
  const bodyCat = catalogue.body;
  const robustCat = catalogue.robust;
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
      const mix = {};
      for (const [name, f] of Object.entries(mixInputs)) {
        const v = f.read();
        if (v !== undefined) mix[name] = v;
      }
      const chosen = directions.filter((el) => el.checked).map((el) => el.value);
      if (chosen.join() !== robustCat.push_directions_default.join()) mix.push_directions = chosen;
      if (Object.keys(mix).length) robust.mix = mix;
    }
    return { body: Object.keys(body).length ? body : null, robust };
  }

  /** A stored run's body and robust objective (a clone's source). */
  function fill(config) {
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

  return { bodyGroup, robustGroup, read, fill, validate, showErrors, clearErrors };
}
