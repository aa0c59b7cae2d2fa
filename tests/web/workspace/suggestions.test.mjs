// workspace/suggestions.js against a fake API: open lists the video's suggestions, a
// pre-label job is followed to its end, an accept job too and the suggestion becomes a
// track, and the state the view renders is all in store.state.suggestions.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Store } from '../../../web/store.js';
import { Suggestions } from '../../../web/workspace/suggestions.js';
import { fakeTimers } from '../fakes.mjs';

const suggestion = (id) => ({ id, query: { t: 0 }, occluded: [false, true], model: 'm' });

class FakeApi {
  constructor() { this.open = [suggestion(1)]; this.jobs = []; this.calls = []; }

  async request(method, path) {
    this.calls.push(`${method} ${path}`);
    if (path.endsWith('/suggestions?status=open')) return structuredClone(this.open);
    if (path.endsWith('/prelabels')) return { queries: [{}, {}], job: { id: 9 } };
    if (path === '/jobs/9') {
      const job = this.jobs.shift();
      if (!job) throw new Error('offline');
      return job;
    }
    if (path === '/suggestions/1/accept') {
      return { job: { id: 9, status: 'queued', progress: 0 }, suggestion: suggestion(1) };
    }
    if (path === '/suggestions/1') return { ...suggestion(1), status: 'accepted', track_id: 5 };
    if (path === '/tracks/5') {
      return { id: 5, keyframes: [], interpolation: 'assist', tag: '', state: 'draft',
        revision: 1, points: [], occluded: [] };
    }
    throw new Error(path);
  }
}

function setup() {
  const store = new Store();
  store.openVideo({ id: 3, n_frames: 2, width: 10, height: 10 }, {});
  const api = new FakeApi();
  const timers = fakeTimers();
  const topics = [];
  store.on('suggestions', (s) => topics.push({ ...s.suggestions }));
  return { store, api, timers, topics, suggestions: new Suggestions({ store, api, timers }) };
}

test('open lists the open suggestions; close forgets the video', async () => {
  const { store, suggestions } = setup();
  await suggestions.open(3);
  assert.deepEqual(store.state.suggestions.items.map((s) => s.id), [1]);
  assert.equal(store.state.suggestions.videoId, 3);
  suggestions.close();
  assert.equal(store.state.suggestions.videoId, null);
});

test('a pre-label job is followed: progress, then the new suggestions', async () => {
  const { store, api, timers, suggestions } = setup();
  await suggestions.open(3);
  await suggestions.prelabel();
  assert.equal(store.state.suggestions.status, 'pre-labelling 2 points…');
  api.jobs.push({ status: 'running', progress: 0.5 }, { status: 'done' });
  await timers.fire();
  assert.equal(store.state.suggestions.status, 'pre-labelling… 50%');
  api.open.push(suggestion(2));
  await timers.fire();
  assert.equal(store.state.suggestions.status, '');
  assert.deepEqual(store.state.suggestions.items.map((s) => s.id), [1, 2]);
  assert.equal(timers.scheduled, 0);
});

test('a failed job says so; a job that cannot be read is given up', async () => {
  const { store, api, timers, suggestions } = setup();
  await suggestions.open(3);
  await suggestions.prelabel();
  api.jobs.push({ status: 'failed', error: 'no model' });
  await timers.fire();
  assert.equal(store.state.suggestions.status, 'pre-labels failed: no model');

  await suggestions.prelabel();
  for (let i = 0; i < 10; i += 1) await timers.fire(); // ten failed reads in a row
  assert.match(store.state.suggestions.status, /^lost track of pre-label job 9/);
  assert.equal(timers.scheduled, 0);
});

test('leaving the video stops following its job', async () => {
  const { api, timers, suggestions } = setup();
  await suggestions.open(3);
  await suggestions.prelabel();
  suggestions.close();
  assert.equal(timers.scheduled, 0);
  assert.ok(!api.calls.includes('GET /jobs/9'));
});

test('accept: a job followed to its end, then a track in the store and the list without it',
  async () => {
    const { store, api, timers, topics, suggestions } = setup();
    await suggestions.open(3);
    await suggestions.accept(store.state.suggestions.items[0]);
    assert.ok(topics.some((s) => s.accepting === 1 && /fitting keyframes/.test(s.status)));
    assert.ok(api.calls.includes('POST /suggestions/1/accept'));
    api.jobs.push({ status: 'running', progress: 0.25 }, { status: 'done', progress: 1 });
    await timers.fire();
    assert.equal(store.state.suggestions.status, 'accepting suggestion 1… 25%');
    assert.equal(store.state.suggestions.accepting, 1);
    api.open = []; // the job has accepted it
    await timers.fire();
    assert.equal(store.state.suggestions.accepting, null);
    assert.equal(store.state.suggestions.status, 'suggestion 1 is now track 5');
    assert.deepEqual(store.state.suggestions.items, []);
    assert.equal(store.selected('track').id, 5);
    assert.equal(timers.scheduled, 0);
  });

test('a failed accept job says so and the suggestion stays', async () => {
  const { store, api, timers, suggestions } = setup();
  await suggestions.open(3);
  await suggestions.accept(store.state.suggestions.items[0]);
  api.jobs.push({ status: 'failed', error: 'no flow' });
  await timers.fire();
  assert.equal(store.state.suggestions.accepting, null);
  assert.equal(store.state.suggestions.status, 'accepting failed: no flow');
  assert.deepEqual(store.state.suggestions.items.map((s) => s.id), [1]);
  assert.ok(!api.calls.includes('GET /tracks/5'));
});

test('leaving the video stops following its accept job', async () => {
  const { store, api, timers, suggestions } = setup();
  await suggestions.open(3);
  await suggestions.accept(store.state.suggestions.items[0]);
  suggestions.close();
  assert.equal(timers.scheduled, 0);
  assert.equal(store.state.suggestions.accepting, null);
  assert.ok(!api.calls.includes('GET /jobs/9'));
});
