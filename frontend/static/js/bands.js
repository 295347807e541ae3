// Human reference bands: from GET /api/reference/bands, or from a band file (CSV with the columns
// of data/reference/walking_normative_bands.csv) that a user loads, e.g. for running.

export const BAND_CITATION = 'Bovi et al. 2011';

/** {percent: [...], vars: {name: {min, mean, max}}, source} from the API's answer. */
export function bandsFromApi(data) {
  if (!data) return null;
  const columns = data.columns || {};
  const percent = data.gait_cycle_percent || columns.gait_cycle_percent || [];
  return {
    percent,
    vars: groupColumns(columns),
    units: data.units || {},
    source: `Human, ${BAND_CITATION} (mean ± SD)`,
    attribution: data.attribution || '',
    gait: 'walk',
  };
}

/** Parses a band file (CSV). Throws an Error saying what is wrong with it. */
export function bandsFromCsv(text, label = 'loaded band file') {
  const lines = text.split(/\r?\n/).map((l) => l.trim()).filter((l) => l && !l.startsWith('#'));
  if (lines.length < 3) throw new Error('The band file needs a header and at least two rows.');
  const header = lines[0].split(',').map((s) => s.trim());
  const pi = header.indexOf('gait_cycle_percent');
  if (pi < 0) throw new Error('The band file has no gait_cycle_percent column.');
  const cols = Object.fromEntries(header.map((name) => [name, []]));
  for (let i = 1; i < lines.length; i += 1) {
    const cells = lines[i].split(',');
    if (cells.length !== header.length) throw new Error(`Row ${i + 1} has ${cells.length} cells, the header ${header.length}.`);
    header.forEach((name, j) => {
      const v = Number(cells[j]);
      if (!Number.isFinite(v)) throw new Error(`Row ${i + 1}, column ${name}: “${cells[j]}” is not a number.`);
      cols[name].push(v);
    });
  }
  const vars = groupColumns(cols);
  if (!Object.keys(vars).length) throw new Error('No column triple NAME_min, NAME_mean, NAME_max found.');
  return { percent: cols.gait_cycle_percent, vars, units: {}, source: `Human, ${label} (mean ± SD)`, attribution: label, gait: null };
}

function groupColumns(columns) {
  const vars = {};
  for (const [key, values] of Object.entries(columns)) {
    const m = key.match(/^(.*)_(min|mean|max)$/);
    if (!m) continue;
    vars[m[1]] = vars[m[1]] || {};
    vars[m[1]][m[2]] = values;
  }
  for (const [name, v] of Object.entries(vars)) if (!v.min || !v.mean || !v.max) delete vars[name];
  return vars;
}
