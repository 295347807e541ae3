// Navigation without reloading: pages call navigate(); app.js renders on the event.

export function navigate(path, { replace = false } = {}) {
  if (replace) window.history.replaceState({}, '', path);
  else window.history.pushState({}, '', path);
  window.dispatchEvent(new Event('gaitlab:navigate'));
}
