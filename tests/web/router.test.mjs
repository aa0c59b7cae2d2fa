// router.js: the hash as a route, and the router showing one page, opening it, and letting
// the page it leaves stop what it runs (fake pages, store and location).
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Router, parseRoute } from '../../web/router.js';
import { Store } from '../../web/store.js';

test('parseRoute reads every route the client has', () => {
  assert.deepEqual(parseRoute('#/login'), { name: 'login', params: {} });
  assert.deepEqual(parseRoute(''), { name: 'projects', params: { pid: null } });
  assert.deepEqual(parseRoute('#/projects'), { name: 'projects', params: { pid: null } });
  assert.deepEqual(parseRoute('#/projects/3'), { name: 'projects', params: { pid: 3 } });
  assert.deepEqual(parseRoute('#/projects/3/dashboard'), { name: 'dashboard',
    params: { pid: 3 } });
  assert.deepEqual(parseRoute('#/videos/7'), { name: 'video',
    params: { vid: 7, reviewTrack: null } });
  assert.deepEqual(parseRoute('#/videos/7/review/12'), { name: 'video',
    params: { vid: 7, reviewTrack: 12 } });
  assert.deepEqual(parseRoute('#/nonsense'), { name: 'projects', params: { pid: null } });
});

function setup({ session = { token: 't' }, hash = '' } = {}) {
  const store = new Store();
  store.state.session = session;
  const log = [];
  const page = (name, fail = false) => ({
    show: (visible) => { if (visible) log.push(`show ${name}`); },
    open: async (params) => {
      log.push(`open ${name} ${JSON.stringify(params)}`);
      if (fail) throw new Error(`${name} failed`);
    },
  });
  const video = { ...page('video', hash === '#/videos/404'),
    leave: () => log.push('leave video') }; // the one page that runs things
  const errors = [];
  const location = { hash };
  const events = { addEventListener: (type, fn) => { events[type] = fn; } };
  const router = new Router({ store, sync: { flushAll: async () => log.push('flush') },
    pages: { login: page('login'), projects: page('projects'), dashboard: page('dashboard'),
      video },
    onError: (err) => errors.push(err.message), location, events });
  return { store, log, errors, location, router, events };
}

test('routes show and open one page; leaving the video flushes and closes it', async () => {
  const { store, log, location, router } = setup({ hash: '#/videos/7' });
  await router.route();
  assert.equal(store.state.route.name, 'video');
  location.hash = '#/projects/2';
  await router.route();
  assert.deepEqual(log, ['show video', 'open video {"vid":7,"reviewTrack":null}',
    'flush', 'leave video', 'show projects', 'open projects {"pid":2}']);
  assert.deepEqual(store.state.route, { name: 'projects', params: { pid: 2 } });
});

test('without a session every route is the login page, remembered for after it', async () => {
  const { store, log, router } = setup({ session: null, hash: '#/projects/2/dashboard' });
  await router.route();
  assert.deepEqual(log, ['show login', 'open login {}']);
  assert.equal(store.state.afterLogin, '#/projects/2/dashboard');
});

test('signed in, the login route is the projects', async () => {
  const { store, router } = setup({ hash: '#/login' });
  await router.route();
  assert.deepEqual(store.state.route, { name: 'projects', params: { pid: null } });
});

test('start goes to the projects or the login; a failing page reports its error', async () => {
  const { location, router } = setup();
  router.start();
  assert.equal(location.hash, '#/projects');
  const failing = setup({ hash: '#/videos/404' });
  await failing.router.route();
  assert.deepEqual(failing.errors, ['video failed']);
});

test('go opens the current route again, or changes the hash', async () => {
  const { log, location, router } = setup({ hash: '#/videos/7' });
  router.go('#/videos/7');
  await new Promise((r) => { setImmediate(r); });
  assert.deepEqual(log, ['show video', 'open video {"vid":7,"reviewTrack":null}']);
  router.go('#/videos/8');
  assert.equal(location.hash, '#/videos/8');
});
