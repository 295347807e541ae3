// The share links of a run, for its owner or an admin (RunOut.allowed_actions has 'share').
import { api } from '../api.js';
import { h, replace, toast } from '../dom.js';
import * as fmt from '../format.js';

export function sharesPanel({ runId }) {
  const element = h('section', { class: 'panel share-panel', id: 'share-panel', 'aria-labelledby': 'share-title' });

  async function render(created = null) {
    const label = h('input', { type: 'text', id: 'share-label', maxlength: '200', placeholder: 'e.g. for Ana' });
    const createBtn = h('button', { type: 'button', class: 'btn', id: 'create-share', text: 'Create share link' });
    const list = h('ul', { class: 'share-list', id: 'share-list' });
    replace(element,
      h('h2', { id: 'share-title', text: 'Share links' }),
      h('p', { class: 'muted small', text: 'A share link shows this run read-only to anyone who has it, without an account. Revoking it stops it at once.' }),
      created ? createdShare(created) : null,
      h('div', { class: 'share-create' },
        h('label', { for: 'share-label', text: 'Label' }), label, createBtn),
      list);
    createBtn.addEventListener('click', async () => {
      createBtn.disabled = true;
      try {
        const share = await api.createShare(runId, label.value.trim());
        await render(share);
        document.getElementById('share-url')?.focus();
      } catch (err) {
        toast(`Could not create the link: ${err.message}`, 'error');
        createBtn.disabled = false;
      }
    });
    let shares = [];
    try { shares = await api.shares(runId); } catch (err) { list.append(h('li', { class: 'muted', text: err.message })); }
    if (!shares.length) list.append(h('li', { class: 'muted small', text: 'No share links yet.' }));
    for (const s of shares) {
      const revoked = Boolean(s.revoked_at);
      list.append(h('li', { dataset: { shareId: s.id, revoked: String(revoked) } },
        h('span', { text: s.label || `link ${s.id}` }),
        h('span', { class: 'muted small', text: ` created ${fmt.dateTime(s.created_at)}${revoked ? `, revoked ${fmt.dateTime(s.revoked_at)}` : ''}` }),
        revoked ? null : h('button', {
          type: 'button', class: 'btn small danger', text: 'Revoke', dataset: { action: 'revoke' },
          aria: { label: `Revoke share link ${s.label || s.id}` },
          on: {
            click: async () => {
              // like cancelling a run, revoking cannot be undone: ask first
              if (!window.confirm(`Revoke the share link "${s.label || `link ${s.id}`}"? Anyone who has it loses access at once; this cannot be undone.`)) return;
              try { await api.revokeShare(s.id); toast('Share link revoked'); render(); } catch (err) { toast(err.message, 'error'); }
            },
          },
        })));
    }
  }

  return { element, render };
}

function createdShare(share) {
  const url = new URL(share.url || `/share/${share.token}`, window.location.origin).toString();
  const input = h('input', { type: 'text', readonly: true, id: 'share-url', value: url, class: 'share-url' });
  const copy = h('button', {
    type: 'button', class: 'btn small', text: 'Copy',
    on: {
      click: async () => {
        try { await navigator.clipboard.writeText(url); toast('Link copied'); } catch { input.select(); toast('Select the link and copy it'); }
      },
    },
  });
  return h('div', { class: 'share-created', role: 'status' },
    h('label', { for: 'share-url', text: 'New link (shown once):' }), input, copy);
}
