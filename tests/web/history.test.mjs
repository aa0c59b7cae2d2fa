// Undo history and the ops it replays: the cursor, redo dropped by a new step, the `set` and
// `retime` ops, and the store recording each edit with both sides.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { History } from '../../web/lib/history.js';
import { retime } from '../../web/lib/keyframes.js';
import { applyObjectOp, applyTrackOp } from '../../web/lib/ops.js';
import { Store } from '../../web/store.js';

test('undo and redo walk the steps; a new step drops what could be redone', () => {
  const h = new History(3);
  assert.equal(h.undo(), null);
  h.push('a'); h.push('b'); h.push('c');
  assert.equal(h.undo(), 'c');
  assert.equal(h.undo(), 'b');
  assert.equal(h.redo(), 'b');
  h.push('d');
  assert.equal(h.canRedo(), false);
  assert.deepEqual(h.steps, ['a', 'b', 'd']);
  h.push('e'); // the limit drops the oldest
  assert.deepEqual(h.steps, ['b', 'd', 'e']);
  assert.equal(h.undo(), 'e');
});

test('retime moves a keyframe between its neighbours only', () => {
  const kfs = [{ t: 0, x: 1, y: 1, kind: 'ENTER' }, { t: 10, x: 2, y: 2, kind: 'MOVE' },
    { t: 20, x: 3, y: 3, kind: 'EXIT' }];
  assert.deepEqual(retime(kfs, 10, 14).map((k) => [k.t, k.kind]),
    [[0, 'ENTER'], [14, 'MOVE'], [20, 'EXIT']]);
  assert.equal(retime(kfs, 10, 20), null, 'onto its neighbour');
  assert.equal(retime(kfs, 10, 25), null, 'past its neighbour');
  assert.equal(retime(kfs, 5, 6), null, 'nothing there');
  assert.equal(retime(kfs, 10, 10), null, 'no move');
  assert.deepEqual(retime(kfs, 0, 3)[0], { t: 3, x: 1, y: 1, kind: 'ENTER' });
  const oneFrame = [{ t: 5, x: 1, y: 1, kind: 'ENTER' }, { t: 5, x: 1, y: 1, kind: 'EXIT' }];
  assert.deepEqual(retime(oneFrame, 5, 9).map((k) => [k.t, k.kind]), [[9, 'ENTER'], [9, 'EXIT']]);
  assert.equal(applyTrackOp({ keyframes: kfs }, { type: 'retime', from: 10, to: 30 }), null);
});

test('set puts the fields back as a whole', () => {
  const track = { keyframes: [], tag: 'x', interpolation: 'assist', id: 3 };
  const fields = { keyframes: [{ t: 1, x: 1, y: 1, kind: 'ENTER' }], tag: 'y',
    interpolation: 'linear' };
  assert.deepEqual(applyTrackOp(track, { type: 'set', fields }), { ...fields, id: 3 });
  assert.deepEqual(applyObjectOp({ label: 'a', boxes: { 0: [0, 0, 1, 1] } },
    { type: 'set', fields: { label: 'b', boxes: {} } }), { label: 'b', boxes: {} });
});

test('the store records every edit with both sides, and not the undo itself', () => {
  const store = new Store();
  store.openVideo({ id: 1, n_frames: 30 }, { id: 1 });
  const key = store.addDoc('track', { tag: '', interpolation: 'assist', keyframes: [] });
  store.edit('track', key, { type: 'click', t: 2, x: 5, y: 6 });
  store.edit('track', key, { type: 'tag', tag: 'nose' });
  assert.equal(store.history.steps.length, 2);
  const step = store.history.undo();
  assert.deepEqual([step.op, step.before.tag, step.after.tag], ['tag', '', 'nose']);
  store.edit('track', key, { type: 'set', fields: step.before }, { record: false });
  assert.equal(store.doc('track', key).tag, '');
  assert.equal(store.doc('track', key).pending.length, 3, 'the undo is saved as an edit');
  assert.equal(store.history.canRedo(), true);
  const removed = store.removeDoc('track', key);
  assert.equal(store.docs('track').length, 0);
  store.reinsertDoc('track', removed, { id: 7, revision: 4, keyframes: [], tag: 'nose',
    interpolation: 'assist', state: 'draft', object_id: null, points: [], occluded: [] });
  assert.equal(store.doc('track', key).id, 7, 'back under its old key');
});
