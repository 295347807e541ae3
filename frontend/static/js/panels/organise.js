// A run's tags, notes, name and place: everyone who reads the run sees its tags, its notes
// (Markdown the API rendered: raw HTML escaped, links only to http, https and mailto) and the
// storage it takes; its owner or an admin (RunOut.allowed_actions has 'edit', 'delete') also
// renames it, edits its tags and notes, archives or deletes it.
import { ApiError, api, may, normalizeRun } from '../api.js';
import { h, replace, toast } from '../dom.js';
import { navigate } from '../router.js';

const MAX_TAGS = 20; // as the API takes them (backend/runs/schemas.py)
const MAX_TAG_LENGTH = 40;
const MAX_NOTES_LENGTH = 20000;

/**
 * getRun() is the page's current run; onChanged(run) gets the run an edit returned.
 */
export function organisePanel({ getRun, runId, readOnly, onChanged }) {
  const element = h('section', { class: 'panel organise-panel', id: 'organise-panel', 'aria-labelledby': 'organise-title' });
  const tagList = h('ul', { class: 'tag-list', id: 'run-tags', aria: { label: 'Tags' } });
  const notes = h('div', { class: 'run-notes', id: 'run-notes' });
  const storage = h('p', { class: 'muted small', id: 'run-storage' });
  const editable = () => !readOnly && may(getRun(), 'edit');
  let editing = false;

  async function save(changes, done) {
    try {
      const run = normalizeRun(await api.updateRun(runId, changes));
      onChanged(run);
      if (done) toast(done);
      return true;
    } catch (err) {
      toast(errorText(err), 'error');
      return false;
    }
  }

  function renderTags(run) {
    const items = run.tags.map((tag) => h('li', { class: 'tag', dataset: { tag } },
      h('span', { text: tag }),
      editable() ? h('button', {
        type: 'button', class: 'tag-remove', text: '×', aria: { label: `Remove tag ${tag}` },
        on: { click: () => save({ tags: run.tags.filter((t) => t !== tag) }, `Tag ${tag} removed`).then(() => document.getElementById('tag-input')?.focus()) },
      }) : null));
    if (!items.length) items.push(h('li', { class: 'muted small', text: 'No tags.' }));
    replace(tagList, items);
  }

  function tagForm(run) {
    const input = h('input', { type: 'text', id: 'tag-input', maxlength: String(MAX_TAG_LENGTH), placeholder: 'e.g. effort-study', autocomplete: 'off' });
    const add = h('button', { type: 'submit', class: 'btn small', id: 'add-tag', text: 'Add tag' });
    return h('form', {
      class: 'inline-form', id: 'tag-form',
      on: {
        submit: async (e) => {
          e.preventDefault();
          const tag = input.value.trim().toLowerCase();
          if (!tag) return;
          if (run.tags.length >= MAX_TAGS && !run.tags.includes(tag)) { toast(`A run takes at most ${MAX_TAGS} tags.`, 'error'); return; }
          if (await save({ tags: [...new Set([...run.tags, tag])] }, `Tag ${tag} added`)) document.getElementById('tag-input')?.focus();
        },
      },
    }, h('label', { for: 'tag-input', text: 'Add a tag' }), input, add);
  }

  function renderNotes(run) {
    if (!run.notesHtml) { replace(notes, h('p', { class: 'muted small', text: 'No notes.' })); return; }
    replace(notes, markdownNodes(run.notesHtml));
  }

  function notesEditor(run) {
    const area = h('textarea', { id: 'notes-input', rows: '8', maxlength: String(MAX_NOTES_LENGTH), value: run.notes });
    area.value = run.notes;
    const saveBtn = h('button', { type: 'submit', class: 'btn primary small', id: 'save-notes', text: 'Save notes' });
    const cancel = h('button', { type: 'button', class: 'btn small', text: 'Cancel', on: { click: () => { editing = false; render(); document.getElementById('edit-notes')?.focus(); } } });
    return h('form', {
      class: 'notes-form', id: 'notes-form',
      on: {
        submit: async (e) => {
          e.preventDefault();
          if (await save({ notes: area.value }, 'Notes saved')) { editing = false; render(); document.getElementById('edit-notes')?.focus(); }
        },
      },
    },
    h('label', { for: 'notes-input', text: 'Notes (Markdown)' }), area,
    h('p', { class: 'muted small', id: 'notes-help', text: 'Markdown: *emphasis*, **strong**, lists, `code`, [links](https://…). HTML is shown as text.' }),
    h('div', { class: 'toolbar' }, saveBtn, cancel));
  }

  function manage(run) {
    const name = h('input', { type: 'text', id: 'rename-input', maxlength: '200', value: run.name || '' });
    name.value = run.name || '';
    const rename = h('form', {
      class: 'inline-form', id: 'rename-form',
      on: {
        submit: async (e) => {
          e.preventDefault();
          if (name.value.trim() === (run.name || '')) return;
          await save({ name: name.value.trim() }, 'Run renamed');
        },
      },
    }, h('label', { for: 'rename-input', text: 'Name' }), name, h('button', { type: 'submit', class: 'btn small', id: 'rename-run', text: 'Rename' }));
    const archive = h('button', {
      type: 'button', class: 'btn', id: 'archive-run', text: run.archived ? 'Unarchive' : 'Archive',
      on: {
        click: async () => {
          if (await save({ archived: !run.archived }, run.archived ? 'Run unarchived' : 'Run archived: hidden from the runs list')) document.getElementById('archive-run')?.focus();
        },
      },
    });
    const remove = may(run, 'delete') ? h('button', {
      type: 'button', class: 'btn danger', id: 'delete-run', text: 'Delete run',
      on: {
        click: async () => {
          const going = !['completed', 'cancelled', 'failed'].includes(run.state);
          const question = `Delete run #${run.id}${going ? ' (it is cancelled first)' : ''} with its generations, candidates, recordings and share links? This cannot be undone.`;
          if (!window.confirm(question)) return;
          try {
            await api.deleteRun(runId);
            toast(`Run #${run.id} deleted`);
            navigate('/');
          } catch (err) {
            toast(errorText(err), 'error');
          }
        },
      },
    }) : null;
    return [rename, h('div', { class: 'toolbar', role: 'toolbar', 'aria-label': 'Organise run', id: 'organise-actions' }, archive, remove)];
  }

  function render() {
    const run = getRun();
    const canEdit = editable();
    renderTags(run);
    renderNotes(run);
    replace(element,
      h('h2', { id: 'organise-title', text: 'Tags and notes' }),
      run.archived ? h('p', { class: 'archived-note', id: 'archived-note', text: 'Archived: hidden from the runs list unless archived runs are shown.' }) : null,
      tagList,
      canEdit ? tagForm(run) : null,
      h('h3', { class: 'notes-title', text: 'Notes' }),
      editing ? notesEditor(run) : notes,
      canEdit && !editing ? h('button', { type: 'button', class: 'btn small', id: 'edit-notes', text: run.notes ? 'Edit notes' : 'Write notes', on: { click: () => { editing = true; render(); document.getElementById('notes-input')?.focus(); } } }) : null,
      canEdit ? manage(run) : null,
      storage);
  }

  async function showStorage() {
    try {
      const s = await api.storage(runId);
      storage.textContent = `Storage: ${bytes(s.total_bytes)} (candidates ${bytes(s.candidates.bytes)} in ${s.candidates.rows} rows, generations ${bytes(s.generations.bytes)}, recordings ${bytes(s.recordings.bytes)}, checkpoints ${bytes(s.checkpoints.bytes)}, events ${bytes(s.events.bytes)})`;
    } catch (err) {
      storage.textContent = `Storage: unknown (${err.message})`;
    }
  }

  return { element, update: render, storage: showStorage };
}

/** The API's answer names the field and the reason ("tags.1: a tag is …"). */
function errorText(err) {
  return err instanceof ApiError ? err.message : String(err);
}

/** "1.2 MB": bytes in decimal units. */
export function bytes(n) {
  if (!Number.isFinite(n)) return '–';
  if (n < 1000) return `${n} B`;
  const units = ['kB', 'MB', 'GB', 'TB'];
  let value = n;
  let unit = -1;
  while (value >= 1000 && unit < units.length - 1) { value /= 1000; unit += 1; }
  return `${value.toFixed(1)} ${units[unit]}`;
}

// The tags the API's Markdown renderer makes (backend/runs/notes.py), and the attributes each
// keeps; anything else is reduced to its text. The headings of a note sit below the panel's.
const TAGS = {
  P: [], EM: [], STRONG: [], CODE: [], PRE: [], UL: [], OL: ['start'], LI: [], BLOCKQUOTE: [],
  HR: [], BR: [], A: ['href'], H1: [], H2: [], H3: [], H4: [], H5: [], H6: [],
};
const HEADING = { H1: 'h4', H2: 'h5', H3: 'h6', H4: 'h6', H5: 'h6', H6: 'h6' };
const SAFE_LINK = /^(https?:|mailto:)/i;

/**
 * The nodes of a note's HTML, rebuilt with createElement from an inert parse (a DOMParser
 * document runs no script and loads nothing): only the tags above, an href only to http,
 * https or mailto, so even a renderer's mistake cannot put markup or a script on the page.
 */
export function markdownNodes(html) {
  const doc = new DOMParser().parseFromString(html, 'text/html');
  return [...rebuild(doc.body).childNodes];
}

function rebuild(source) {
  const out = document.createDocumentFragment();
  for (const node of source.childNodes) {
    if (node.nodeType === Node.TEXT_NODE) { out.append(document.createTextNode(node.textContent)); continue; }
    if (node.nodeType !== Node.ELEMENT_NODE) continue;
    const allowed = TAGS[node.tagName];
    if (!allowed) { out.append(document.createTextNode(node.textContent)); continue; }
    const href = node.getAttribute('href');
    if (node.tagName === 'A' && !(href && SAFE_LINK.test(href.trim()))) { out.append(rebuild(node)); continue; }
    const el = document.createElement(HEADING[node.tagName] || node.tagName.toLowerCase());
    for (const name of allowed) {
      const value = node.getAttribute(name);
      if (value !== null) el.setAttribute(name, value);
    }
    if (node.tagName === 'A') el.setAttribute('rel', 'noopener noreferrer nofollow');
    el.append(rebuild(node));
    out.append(el);
  }
  return out;
}
