// The user's page (/account): who is signed in, and their webhooks with the delivery log.
import { api, session } from '../api.js';
import { h, replace } from '../dom.js';
import { webhooksPanel } from '../panels/webhooks.js';

export async function accountPage(main) {
  if (!session.me) session.me = await api.me();
  const me = session.me;
  const panel = webhooksPanel();
  replace(main,
    h('section', { class: 'panel', 'aria-labelledby': 'account-title' },
      h('h1', { id: 'account-title', text: 'Your account' }),
      h('p', {}, 'Signed in as ', h('strong', { id: 'account-name', text: me.name }), me.is_admin ? ' (admin)' : '', '.')),
    panel.element);
  await panel.render();
  return panel.stop;
}
