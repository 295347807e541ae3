// A user's webhooks: create one (its secret shown once), send a test delivery, delete one, and
// the delivery log with every attempt, refreshed while the page is open.
import { messageFor, request } from '../api.js';
import { h, replace, toast } from '../dom.js';
import * as fmt from '../format.js';

const EVENTS = [
  ['run.state_changed', 'Run state changes', 'queued, running, paused, completed, cancelled, failed'],
  ['run.criteria_met', 'Criteria met', 'the first generation whose best walks 20 s without a fall at the target speed (±0.1 m/s)'],
  ['run.stagnated', 'Stagnation', 'no improvement of the best in the number of generations below'],
];
const REFRESH_MS = 3000;

const webhooksApi = {
  list: () => request('/webhooks').then((d) => d.items || []),
  create: (body) => request('/webhooks', { method: 'POST', body }),
  remove: (id) => request(`/webhooks/${encodeURIComponent(id)}`, { method: 'DELETE' }),
  test: (id) => request(`/webhooks/${encodeURIComponent(id)}/test`, { method: 'POST' }),
  deliveries: () => request('/webhooks/deliveries').then((d) => d.items || []),
};

function field(id, label, input, hint) {
  input.id = id;
  const error = h('p', { class: 'field-error', id: `${id}-error`, 'aria-live': 'polite' });
  input.setAttribute('aria-describedby', [hint ? `${id}-hint` : null, `${id}-error`].filter(Boolean).join(' '));
  return {
    input,
    error,
    element: h('div', { class: 'field' },
      h('label', { for: id, text: label }), input,
      hint ? h('p', { class: 'hint', id: `${id}-hint`, text: hint }) : null,
      error),
  };
}

export function webhooksPanel() {
  const element = h('section', { class: 'panel webhooks-panel', id: 'webhooks-panel', 'aria-labelledby': 'webhooks-title' });
  const log = h('section', { class: 'panel', id: 'delivery-log-panel', 'aria-labelledby': 'deliveries-title' });
  const wrapper = h('div', {}, element, log);
  let timer = null;
  let hooks = [];

  function form(created) {
    const url = field('webhook-url', 'URL', h('input', { type: 'url', name: 'url', required: true, maxlength: '2000', placeholder: 'https://lab.example.org/hook', spellcheck: 'false' }),
      'An http:// or https:// address; each notice is POSTed to it as JSON, signed with the secret.');
    const description = field('webhook-description', 'Description', h('input', { type: 'text', name: 'description', maxlength: '200' }));
    const stagnation = field('webhook-stagnation', 'Stagnation after (generations)', h('input', { type: 'number', name: 'stagnation_generations', min: '1', max: '10000', step: '1', value: '20', required: true }));
    const boxes = EVENTS.map(([name, label, hint]) => {
      const id = `webhook-event-${name.split('.')[1]}`;
      const box = h('input', { type: 'checkbox', id, name: 'events', value: name, checked: true, 'aria-describedby': `${id}-hint` });
      return { box, element: h('div', { class: 'check' }, box, ' ', h('label', { for: id, text: label }), h('span', { class: 'hint', id: `${id}-hint`, text: ` — ${hint}` })) };
    });
    const eventsError = h('p', { class: 'field-error', id: 'webhook-events-error', 'aria-live': 'polite' });
    const submit = h('button', { type: 'submit', class: 'btn primary', id: 'create-webhook', text: 'Add webhook' });
    const el = h('form', { class: 'webhook-form', id: 'webhook-form', 'aria-labelledby': 'webhook-form-title', novalidate: true },
      h('h3', { id: 'webhook-form-title', text: 'Add a webhook' }),
      url.element, description.element,
      h('fieldset', { class: 'field' }, h('legend', { text: 'Sent on' }), boxes.map((b) => b.element), eventsError),
      stagnation.element,
      h('div', { class: 'actions' }, submit));
    const fields = { url, description, stagnation_generations: stagnation };
    el.addEventListener('submit', async (ev) => {
      ev.preventDefault();
      for (const f of Object.values(fields)) { f.error.textContent = ''; f.input.removeAttribute('aria-invalid'); }
      eventsError.textContent = '';
      const body = {
        url: url.input.value.trim(),
        description: description.input.value.trim(),
        events: boxes.filter((b) => b.box.checked).map((b) => b.box.value),
        stagnation_generations: Number(stagnation.input.value),
      };
      submit.disabled = true;
      try {
        const hook = await webhooksApi.create(body);
        await render(hook);
        document.getElementById('webhook-secret')?.focus();
      } catch (err) {
        submit.disabled = false;
        const errors = err.fields || {};
        let first = null;
        for (const [name, f] of Object.entries(fields)) {
          const message = messageFor(errors, name);
          if (message) { f.error.textContent = message; f.input.setAttribute('aria-invalid', 'true'); first = first || f.input; }
        }
        const eventsMessage = messageFor(errors, 'events');
        if (eventsMessage) eventsError.textContent = eventsMessage;
        if (first) first.focus();
        else if (!eventsMessage) toast(`Could not add the webhook: ${err.message}`, 'error');
      }
    });
    return h('div', {}, created ? createdSecret(created) : null, el);
  }

  async function render(created = null) {
    const list = h('ul', { class: 'share-list webhook-list', id: 'webhook-list' });
    replace(element,
      h('h2', { id: 'webhooks-title', text: 'Webhooks' }),
      h('p', { class: 'muted small' }, 'Your runs\' notices, POSTed as JSON to each URL and signed with its secret (',
        h('code', { text: 'X-Gaitlab-Signature' }), ' over ', h('code', { text: 'X-Gaitlab-Timestamp' }),
        ' and the body; the README shows how to check it). A failed delivery is tried again with a growing wait.'),
      list,
      form(created));
    try { hooks = await webhooksApi.list(); } catch (err) { list.append(h('li', { class: 'muted', text: err.message })); return; }
    if (!hooks.length) list.append(h('li', { class: 'muted small', text: 'No webhooks yet.' }));
    for (const hook of hooks) {
      const name = hook.description || hook.url;
      list.append(h('li', { dataset: { webhookId: hook.id } },
        h('span', { class: 'webhook-url', text: hook.url }),
        hook.description ? h('span', { class: 'muted small', text: ` ${hook.description}` }) : null,
        h('span', { class: 'muted small', text: ` ${hook.events.map(eventLabel).join(', ')}; stagnation after ${hook.stagnation_generations}` }),
        h('button', {
          type: 'button', class: 'btn small', text: 'Send test delivery', dataset: { action: 'test' },
          aria: { label: `Send test delivery to ${name}` },
          on: { click: async () => { try { await webhooksApi.test(hook.id); toast('Test delivery queued'); refreshLog(); } catch (err) { toast(err.message, 'error'); } } },
        }),
        h('button', {
          type: 'button', class: 'btn small danger', text: 'Delete', dataset: { action: 'delete' },
          aria: { label: `Delete webhook ${name}` },
          on: {
            click: async () => {
              if (!window.confirm(`Delete the webhook ${hook.url}? Its delivery log goes with it; this cannot be undone.`)) return;
              try { await webhooksApi.remove(hook.id); toast('Webhook deleted'); await render(); } catch (err) { toast(err.message, 'error'); }
            },
          },
        })));
    }
    await refreshLog();
    if (!timer) timer = setInterval(refreshLog, REFRESH_MS);
  }

  async function refreshLog() {
    let items;
    try { items = await webhooksApi.deliveries(); } catch (err) { replace(log, h('h2', { id: 'deliveries-title', text: 'Delivery log' }), h('p', { class: 'muted', text: err.message })); return; }
    const urls = Object.fromEntries(hooks.map((w) => [w.id, w.url]));
    const rows = items.map((d) => h('tr', { dataset: { deliveryId: d.id, state: d.state } },
      h('td', { text: fmt.dateTime(d.created_at) }),
      h('td', { class: 'webhook-url', text: urls[d.webhook_id] || `webhook ${d.webhook_id}` }),
      h('td', {}, eventLabel(d.event), d.run_id ? h('span', {}, ' · ', h('a', { href: `/runs/${d.run_id}`, 'data-nav': true, text: `run ${d.run_id}` })) : null),
      h('td', {}, h('span', { class: `badge delivery-${d.state}`, text: d.state }),
        d.state === 'pending' && d.next_attempt_at && d.attempts ? h('span', { class: 'muted small', text: ` next try ${fmt.dateTime(d.next_attempt_at)}` }) : null),
      h('td', {}, h('ol', { class: 'attempts' }, d.log.map((a) => h('li', { dataset: { attempt: a.attempt } },
        a.status_code !== null ? `HTTP ${a.status_code}` : a.error,
        h('span', { class: 'muted small', text: ` ${fmt.num(a.duration_ms, 0)} ms` })))))));
    replace(log,
      h('h2', { id: 'deliveries-title', text: 'Delivery log' }),
      items.length
        ? h('div', { class: 'table-scroll' }, h('table', { class: 'delivery-log', id: 'delivery-log' },
          h('caption', { class: 'visually-hidden', text: 'Your latest webhook deliveries, newest first, with every attempt' }),
          h('thead', {}, h('tr', {}, ['When', 'Webhook', 'Event', 'State', 'Attempts'].map((t) => h('th', { scope: 'col', text: t })))),
          h('tbody', {}, rows)))
        : h('p', { class: 'muted small', id: 'delivery-log-empty', text: 'No deliveries yet.' }));
  }

  function stop() {
    if (timer) clearInterval(timer);
    timer = null;
  }

  return { element: wrapper, render, stop };
}

function eventLabel(name) {
  const known = EVENTS.find(([n]) => n === name);
  return known ? known[1] : name === 'webhook.test' ? 'Test' : name;
}

function createdSecret(hook) {
  const input = h('input', { type: 'text', readonly: true, id: 'webhook-secret', value: hook.secret, class: 'share-url' });
  const copy = h('button', {
    type: 'button', class: 'btn small', text: 'Copy',
    on: { click: async () => { try { await navigator.clipboard.writeText(hook.secret); toast('Secret copied'); } catch { input.select(); toast('Select the secret and copy it'); } } },
  });
  return h('div', { class: 'share-created', role: 'status' },
    h('label', { for: 'webhook-secret', text: 'Signing secret (shown once):' }), input, copy);
}
