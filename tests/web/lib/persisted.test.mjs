// lib/persisted.js: versioned records in a fake localStorage; preferences from an old,
// unknown or damaged record fall back to the defaults without throwing.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { DEFAULT_PREFS, PREFS, SESSION, load, loadPrefs, save, savePrefs }
  from '../../../web/lib/persisted.js';
import { Store } from '../../../web/store.js';

class FakeStorage {
  constructor(items = {}) { this.items = new Map(Object.entries(items)); }

  getItem(name) { return this.items.get(name) ?? null; }

  setItem(name, value) { this.items.set(name, String(value)); }

  removeItem(name) { this.items.delete(name); }
}

test('a record is written with its version and read back without it', () => {
  const storage = new FakeStorage();
  savePrefs(storage, { speed: 2, step: 5, magnifier: false });
  assert.deepEqual(JSON.parse(storage.getItem('tapvid.prefs')),
    { v: PREFS.version, speed: 2, step: 5, magnifier: false });
  assert.deepEqual(loadPrefs(storage), { speed: 2, step: 5, magnifier: false });
  save(storage, SESSION, { token: 't' });
  assert.deepEqual(load(storage, SESSION), { token: 't' });
  save(storage, SESSION, null);
  assert.equal(storage.getItem('tapvid.session'), null);
});

test('old, unknown and damaged records read as absent: the defaults', () => {
  const records = [
    null, // never saved
    JSON.stringify({ speed: 2, step: 5, magnifier: false }), // before versions
    JSON.stringify({ v: PREFS.version + 1, speed: 2, step: 5 }), // a newer client's
    JSON.stringify({ v: '1', speed: 2 }),
    '{not json',
    '42',
    'null',
  ];
  for (const record of records) {
    const storage = new FakeStorage(record === null ? {} : { 'tapvid.prefs': record });
    assert.deepEqual(loadPrefs(storage), DEFAULT_PREFS, String(record));
    assert.equal(load(storage, PREFS), null);
  }
  assert.deepEqual(loadPrefs(null), DEFAULT_PREFS); // no storage at all (node tests)
});

test('a field that is not usable falls back alone', () => {
  const storage = new FakeStorage({ 'tapvid.prefs': JSON.stringify(
    { v: PREFS.version, speed: -1, step: 2.5, magnifier: false }) });
  assert.deepEqual(loadPrefs(storage), { speed: 1, step: 10, magnifier: false });
});

test('a storage that throws on reading is no storage', () => {
  const storage = { getItem() { throw new Error('SecurityError'); } };
  assert.deepEqual(loadPrefs(storage), DEFAULT_PREFS);
  assert.equal(load(storage, SESSION), null);
});

test('the store starts from the stored preferences and keeps them', () => {
  const storage = new FakeStorage({ 'tapvid.prefs': JSON.stringify(
    { v: PREFS.version, speed: 0.5, step: 25, magnifier: false }) });
  const store = new Store({ storage });
  assert.equal(store.state.speed, 0.5);
  assert.equal(store.state.step, 25);
  assert.equal(store.state.display.magnifier, false);
  store.setStep(7);
  assert.equal(loadPrefs(storage).step, 7);
  assert.deepEqual(new Store({ storage: new FakeStorage({ 'tapvid.prefs': '{"v": 0}' }) })
    .state.speed, DEFAULT_PREFS.speed);
});
