// Store + autosave against a fake API: saves, coalescing, and a 409 resolved by replaying
// the local edits on the server's newer revision.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ApiError } from '../../web/api.js';
import { linearDense, sortKeyframes } from '../../web/lib/keyframes.js';
import { Store } from '../../web/store.js';
import { Sync } from '../../web/sync.js';

class FakeServer {
  constructor() { this.tracks = new Map(); this.calls = []; this.nextId = 1; }

  stored(body, id, revision) {
    const keyframes = sortKeyframes(body.keyframes);
    return { id, video_id: 1, object_id: body.object_id ?? null, revision, tag: body.tag ?? '',
      interpolation: body.interpolation ?? 'assist', state: 'draft', keyframes,
      ...linearDense(keyframes, 50), method: 'linear', note: null };
  }

  async createTrack(vid, body) {
    this.calls.push(['POST', body]);
    const track = this.stored(body, this.nextId++, 1);
    this.tracks.set(track.id, track);
    return structuredClone(track);
  }

  async updateTrack(id, body) {
    this.calls.push(['PUT', body]);
    const current = this.tracks.get(id);
    if (body.base_revision !== current.revision) throw new ApiError(409, 'stale');
    const track = this.stored({ ...current, ...body }, id, current.revision + 1);
    this.tracks.set(id, track);
    return structuredClone(track);
  }

  async track(id) { return structuredClone(this.tracks.get(id)); }

  async interpolate(vid, body) { return linearDense(body.keyframes, 50); }
}

const settle = async (store, sync) => {
  for (let i = 0; i < 200; i += 1) {
    await new Promise((r) => setTimeout(r, 2));
    if (store.saveSummary().state === 'saved' && !sync.busy.size && !sync.waiting.size) return;
  }
  throw new Error(`not settled: ${store.saveSummary().state}`);
};

function setup() {
  const server = new FakeServer();
  const store = new Store();
  store.openVideo({ id: 1, n_frames: 50, width: 100, height: 80 }, { max_objects: 3 });
  const sync = new Sync({ store, api: server, delay: 1, retry: 5 });
  const key = store.addDoc('track', { tag: '', interpolation: 'assist', keyframes: [],
    state: 'draft', objectId: null });
  return { server, store, sync, key };
}

test('edits are saved: first as a POST, then PUTs on the latest revision', async () => {
  const { server, store, sync, key } = setup();
  store.edit('track', key, { type: 'click', t: 0, x: 10, y: 10 });
  await settle(store, sync);
  store.edit('track', key, { type: 'click', t: 20, x: 30, y: 20 });
  store.edit('track', key, { type: 'exit', t: 25, x: 30, y: 20 });
  await settle(store, sync);
  const doc = store.doc('track', key);
  assert.equal(doc.id, 1);
  assert.equal(doc.revision, 2);
  assert.deepEqual(server.calls.map((c) => c[0]), ['POST', 'PUT']);
  assert.deepEqual(server.tracks.get(1).keyframes.map((k) => k.kind), ['ENTER', 'MOVE', 'EXIT']);
});

test('a 409 replays the local edits on the newer revision and keeps both', async () => {
  const { server, store, sync, key } = setup();
  store.edit('track', key, { type: 'click', t: 0, x: 10, y: 10 });
  await settle(store, sync);
  // Another session adds a keyframe at t=10 and sets a tag.
  const other = server.tracks.get(1);
  await server.updateTrack(1, { base_revision: 1, tag: 'wheel',
    keyframes: [...other.keyframes, { t: 10, x: 50, y: 50, kind: 'MOVE' }] });
  const seen = [];
  store.on('save', () => seen.push(store.saveSummary().state));
  store.edit('track', key, { type: 'click', t: 30, x: 70, y: 60 });
  await settle(store, sync);
  assert.ok(seen.includes('conflict'), seen.join(','));
  const stored = server.tracks.get(1);
  assert.equal(stored.revision, 3);
  assert.equal(stored.tag, 'wheel');
  assert.deepEqual(stored.keyframes.map((k) => k.t), [0, 10, 30]);
  assert.deepEqual(store.doc('track', key).keyframes, stored.keyframes);
  assert.equal(store.saveSummary().conflicts, 1);
});

test('edits made while a save is in flight are saved afterwards', async () => {
  const { server, store, sync, key } = setup();
  store.edit('track', key, { type: 'click', t: 0, x: 1, y: 1 });
  await new Promise((r) => setTimeout(r, 3));
  store.edit('track', key, { type: 'click', t: 5, x: 2, y: 2 });
  store.edit('track', key, { type: 'click', t: 9, x: 3, y: 3 });
  await settle(store, sync);
  assert.deepEqual(server.tracks.get(1).keyframes.map((k) => k.t), [0, 5, 9]);
});

test('a refused edit leaves the doc alone and says why', () => {
  const { store, key } = setup();
  assert.equal(store.edit('track', key, { type: 'exit', t: 3, x: 0, y: 0 }), false);
  assert.match(store.state.notice, /not in a visible stretch/);
  assert.equal(store.doc('track', key).pending.length, 0);
});
