// The router: reads the URL hash as a route and shows its page. Routes: #/login,
// #/projects[/ID], #/projects/ID/dashboard (the lead's page), #/videos/ID[/review/TRACK].
// Without a session every route shows the login page and is remembered for after it.
//
// A page is { show(visible), open(params), leave() }: the router shows one and hides the
// rest, records the route in the store, opens the page, and lets the page it leaves stop
// what it runs (the annotation page its playback, polls and heartbeat).

/** The route a hash names: { name: 'login' | 'projects' | 'dashboard' | 'video', params }. */
export function parseRoute(hash) {
  const parts = hash.replace(/^#\/?/, '').split('/').filter(Boolean);
  if (parts[0] === 'login') return { name: 'login', params: {} };
  if (parts[0] === 'projects' && parts[2] === 'dashboard') {
    return { name: 'dashboard', params: { pid: Number(parts[1]) } };
  }
  if (parts[0] === 'videos' && parts[1]) {
    return { name: 'video', params: { vid: Number(parts[1]),
      reviewTrack: parts[2] === 'review' ? Number(parts[3]) : null } };
  }
  return { name: 'projects', params: { pid: parts[0] === 'projects' && parts[1]
    ? Number(parts[1]) : null } };
}

export class Router {
  /** `pages`: a page per route name; `onError(err)` when a page fails to open. */
  constructor({ store, sync, pages, onError, location = window.location, events = window }) {
    Object.assign(this, { store, sync, pages, onError, location });
    events.addEventListener('hashchange', () => this.route());
  }

  /** Route the current hash; with none, go to the projects (or the login page). */
  start() {
    if (!this.location.hash) {
      this.location.hash = this.store.state.session ? '#/projects' : '#/login';
    } else {
      this.route();
    }
  }

  /** Go to `hash`; when it is the current one, route it again (the page reopens). */
  go(hash) {
    if (this.location.hash === hash) this.route();
    else this.location.hash = hash;
  }

  async route() {
    const { store } = this;
    if (store.state.route.name === 'video') await this.sync.flushAll();
    let { name, params } = parseRoute(this.location.hash);
    if (!store.state.session) {
      if (name !== 'login') store.state.afterLogin = this.location.hash || '#/projects';
      ({ name, params } = { name: 'login', params: {} });
    } else if (name === 'login') {
      ({ name, params } = { name: 'projects', params: { pid: null } });
    }
    const left = store.state.route.name;
    if (left !== name) this.pages[left]?.leave?.();
    for (const [page, view] of Object.entries(this.pages)) view.show(page === name);
    store.setRoute(name, params);
    try {
      await this.pages[name].open(params);
    } catch (err) {
      this.onError(err);
    }
  }
}
