// The single-page app: routes, navigation and the account box.
import { adoptTokenFromUrl, api, auth, session, setToken } from './api.js';
import { loadCatalogue } from './catalogue.js';
import { navigate } from './router.js';
import { h, replace } from './dom.js';
import { runsPage } from './pages/runs.js';
import { newRunPage } from './pages/new-run.js';
import { runPage } from './pages/run.js';
import { comparePage } from './pages/compare.js';
import { libraryPage } from './pages/library.js';
import { accountPage } from './pages/account.js';

const routes = [
  { pattern: /^\/$/, page: runsPage, title: 'Runs' },
  { pattern: /^\/new\/?$/, page: newRunPage, title: 'New run' },
  { pattern: /^\/compare\/?$/, page: comparePage, title: 'Compare runs' },
  { pattern: /^\/library\/?$/, page: libraryPage, title: 'Gait library against speed' },
  { pattern: /^\/account\/?$/, page: accountPage, title: 'Your account' },
  { pattern: /^\/runs\/([^/]+)\/?$/, page: (main, m) => runPage(main, { runId: decodeURIComponent(m[1]) }), title: 'Run' },
  { pattern: /^\/share\/([^/]+)\/?$/, page: (main, m) => runPage(main, { shareToken: decodeURIComponent(m[1]) }), title: 'Shared run' },
];

let cleanup = null;
let navigation = 0;
let moved = false; // the next render follows a link inside the app (focus moves to the page)

async function render() {
  if (typeof cleanup === 'function') {
    try { cleanup(); } catch (err) { console.error(err); }
  }
  cleanup = null;
  const main = document.getElementById('main');
  const path = window.location.pathname;
  const isShare = path.startsWith('/share/');
  document.body.classList.toggle('share-mode', isShare);
  markNav(path);
  navigation += 1;
  const current = navigation;
  for (const route of routes) {
    const m = path.match(route.pattern);
    if (!m) continue;
    document.title = `${route.title} · gaitlab`;
    // Each page draws into its own view: a page still loading when the user moves on writes
    // into a detached view, and its cleanup runs as soon as it is known.
    const view = h('div', { class: 'view' });
    replace(main, view);
    if (!isShare && !auth.token) {
      renderLogin(view);
      return;
    }
    try {
      if (moved) { moved = false; window.scrollTo(0, 0); main.focus({ preventScroll: true }); }
      const done = await route.page(view, m);
      if (current === navigation) cleanup = done;
      else if (typeof done === 'function') done();
    } catch (err) {
      if (current === navigation) replace(view, errorBox(err));
    }
    return;
  }
  document.title = 'Not found · gaitlab';
  replace(main, h('section', { class: 'panel' }, h('h1', { text: 'Page not found' }),
    h('p', {}, h('a', { href: '/', 'data-nav': true, text: 'Back to the runs' }))));
}

export function errorBox(err) {
  const status = err && err.status;
  const box = h('section', { class: 'panel error-panel', role: 'alert' },
    h('h1', { text: status === 404 ? 'Not found' : status === 401 || status === 403 ? 'Not allowed' : 'Something went wrong' }),
    h('p', { text: err && err.message ? err.message : String(err) }));
  if (status === 401 && !document.body.classList.contains('share-mode')) {
    box.append(h('p', {}, 'The stored API token was refused. ',
      h('button', { type: 'button', class: 'btn', text: 'Sign in again', on: { click: () => { setToken(null); renderAccount(); render(); } } })));
  }
  return box;
}

function markNav(path) {
  for (const a of document.querySelectorAll('.mainnav a')) {
    const href = a.getAttribute('href');
    const current = href === '/' ? path === '/' || path.startsWith('/runs/') : path.startsWith(href);
    if (current) a.setAttribute('aria-current', 'page');
    else a.removeAttribute('aria-current');
  }
}

function renderLogin(main) {
  document.title = 'Sign in · gaitlab';
  const input = h('input', { id: 'login-token', name: 'token', type: 'password', required: true, autocomplete: 'current-password', spellcheck: 'false' });
  const error = h('p', { class: 'field-error', id: 'login-token-error', 'aria-live': 'polite' });
  input.setAttribute('aria-describedby', 'login-token-hint login-token-error');
  const form = h('form', { class: 'panel login', 'aria-labelledby': 'login-title' },
    h('h1', { id: 'login-title', text: 'Sign in' }),
    h('div', { class: 'field' },
      h('label', { for: 'login-token', text: 'API token' }),
      input,
      h('p', { class: 'hint', id: 'login-token-hint' }, h('code', { text: 'gaitlab up' }), ' prints the admin token and opens the dashboard with it.'),
      error),
    h('div', { class: 'actions' }, h('button', { type: 'submit', class: 'btn primary', text: 'Sign in' })));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    error.textContent = '';
    setToken(input.value.trim());
    try {
      session.me = await api.me();
    } catch (err) {
      setToken(null);
      error.textContent = err.status === 401 ? 'This token is not valid.' : err.message;
      input.setAttribute('aria-invalid', 'true');
      input.focus();
      return;
    }
    renderAccount();
    render();
  });
  replace(main, form);
  input.focus();
}

async function renderAccount() {
  const box = document.getElementById('account');
  if (document.body.classList.contains('share-mode') || window.location.pathname.startsWith('/share/')) {
    replace(box, h('span', { class: 'muted', text: 'Shared, read-only' }));
    return;
  }
  if (!auth.token) { replace(box); return; }
  if (!session.me) {
    try { session.me = await api.me(); } catch { session.me = null; }
  }
  const name = session.me ? (session.me.name || session.me.username || `user ${session.me.id}`) : 'signed in';
  replace(box,
    h('a', { class: 'who', href: '/account', 'data-nav': true, title: 'Your account and webhooks' }, name, session.me && session.me.is_admin ? h('span', { class: 'tag', text: 'admin' }) : null),
    h('button', {
      type: 'button', class: 'btn small', text: 'Sign out',
      on: { click: () => { setToken(null); session.me = null; renderAccount(); navigate('/'); } },
    }));
}

function interceptLinks(ev) {
  if (ev.defaultPrevented || ev.button !== 0 || ev.metaKey || ev.ctrlKey || ev.shiftKey || ev.altKey) return;
  const a = ev.target.closest('a[href]');
  if (!a || a.target || a.hasAttribute('download')) return;
  const url = new URL(a.href, window.location.href);
  if (url.origin !== window.location.origin || url.pathname.startsWith('/api') || url.pathname.startsWith('/docs') || url.pathname.startsWith('/static')) return;
  ev.preventDefault();
  navigate(url.pathname + url.search);
}

/**
 * A link carried another account's token while someone is signed in: ask before switching
 * (signing a browser in behind its user's back is a login forgery).
 */
function offerSwitch(token) {
  const current = session.me ? session.me.name : 'the current account';
  const box = h('section', { class: 'panel notice switch-account', id: 'switch-account', role: 'alertdialog', 'aria-labelledby': 'switch-title', 'aria-describedby': 'switch-text' });
  const keep = h('button', { type: 'button', class: 'btn primary', id: 'switch-keep', text: 'Stay signed in' });
  const change = h('button', { type: 'button', class: 'btn', id: 'switch-accept', text: 'Switch account' });
  replace(box,
    h('h2', { id: 'switch-title', text: 'This link signs in with another token' }),
    h('p', { id: 'switch-text', text: `You are signed in as ${current}. Open the link as its token's account instead? Only switch if you asked for this link.` }),
    h('div', { class: 'actions' }, keep, change));
  keep.addEventListener('click', () => box.remove());
  change.addEventListener('click', () => {
    box.remove();
    setToken(token);
    session.me = null;
    renderAccount();
    render();
  });
  document.getElementById('main').before(box);
  keep.focus();
}

async function start() {
  const { pending } = adoptTokenFromUrl();
  if (window.location.pathname.startsWith('/share/')) auth.share = decodeURIComponent(window.location.pathname.split('/')[2] || '');
  document.addEventListener('click', interceptLinks);
  window.addEventListener('popstate', render);
  window.addEventListener('gaitlab:navigate', () => { moved = true; render(); });
  renderAccount();
  // The pages read the catalogue's labels and states; a page that needs more (the new-run form)
  // waits for it itself, so a catalogue that does not load yet shows on that page.
  await loadCatalogue().catch((err) => console.warn('catalogue not loaded:', err.message)).finally(render);
  if (pending) {
    if (!session.me) session.me = await api.me().catch(() => null);
    offerSwitch(pending);
  }
}

start();
