// Suspicious frames of the review view, and the manual's shortcut table (docs/annotating.md)
// against the code's.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';

import { keyLabel, SHORTCUTS } from '../../web/lib/shortcuts.js';
import {
  changedFrames, jerkyFrames, mergeFrames, mergeModelFrames, nextFrame, secondDifferences,
  suspiciousFrames,
} from '../../web/lib/suspicious.js';

const line = (n, f = (t) => [10 + 2 * t, 20 + t]) => Array.from({ length: n }, (_, t) => f(t));

test('frames displaced more than 2 px from the previous revision, or changing visibility', () => {
  const before = line(10);
  const after = before.map((p, t) => (t === 4 ? [p[0] + 1.9, p[1]] : t === 6 ? [p[0], p[1] + 2.1]
    : p));
  after[8] = null;
  assert.deepEqual(changedFrames(after, before), [6, 8]);
  assert.deepEqual(changedFrames(after, null), []);
  assert.deepEqual(changedFrames(after, before, { changePx: 1 }), [4, 6, 8]);
});

test('a spike far above the median second difference is jerky; a straight track has none', () => {
  assert.deepEqual(jerkyFrames(line(20)), []);
  const wobbly = line(20, (t) => [t * 3 + (t % 2) * 0.5, 5]); // median second difference 1
  assert.deepEqual(jerkyFrames(wobbly), []);
  const spike = line(20);
  spike[9] = [spike[9][0] + 12, spike[9][1]];
  // 9 itself (|d2| = 24) and its neighbours (12): all above max(6 * median 0, 3 px)
  assert.deepEqual(jerkyFrames(spike), [8, 9, 10]);
  assert.deepEqual(jerkyFrames(spike, { jerkMinPx: 13 }), [9]);
  const d = secondDifferences([[0, 0], [1, 0], null, [3, 0], [4, 0], [5, 0]]);
  assert.deepEqual(d, [null, null, null, null, 0, null], 'occluded neighbours give no value');
});

test('both kinds merge sorted and distinct, with the model\'s frames when it answered', () => {
  const before = line(20);
  const after = line(20);
  after[9] = [after[9][0] + 12, after[9][1]];
  assert.deepEqual(suspiciousFrames(after, before), [8, 9, 10]);
  assert.deepEqual(mergeFrames([[5, 3], [3, 1.5, -1, 30, 7]], 20), [3, 5, 7]);
  const frames = [8, 9, 10];
  assert.deepEqual(mergeModelFrames(frames, { suspicious_frames: [2, 9, 55] }, 20), [2, 8, 9, 10]);
  assert.equal(mergeModelFrames(frames, null), frames);
});

test('next and previous suspicious frame from the current one', () => {
  const frames = [3, 8, 15];
  assert.equal(nextFrame(frames, 0, 1), 3);
  assert.equal(nextFrame(frames, 8, 1), 15);
  assert.equal(nextFrame(frames, 15, 1), null);
  assert.equal(nextFrame(frames, 8, -1), 3);
  assert.equal(nextFrame(frames, 3, -1), null);
  assert.equal(nextFrame([], 3, 1), null);
});

test('the manual\'s shortcut table lists exactly the keys of SHORTCUTS', () => {
  const readme = readFileSync(new URL('../../docs/annotating.md', import.meta.url), 'utf8');
  const start = readme.indexOf('| Keys | Action |');
  assert.ok(start >= 0, 'docs/annotating.md has a "| Keys | Action |" table');
  const rows = readme.slice(start).split('\n').slice(2);
  const table = rows.slice(0, rows.findIndex((r) => !r.startsWith('|'))).join('\n');
  const listed = new Set([...table.matchAll(/`([^`]+)`/g)].map((m) => m[1]));
  const bound = new Set(SHORTCUTS.flatMap((s) => s.keys).map(keyLabel));
  assert.deepEqual([...bound].filter((k) => !listed.has(k)), [], 'bound but not in the table');
  assert.deepEqual([...listed].filter((k) => !bound.has(k)), [], 'in the table but not bound');
});
