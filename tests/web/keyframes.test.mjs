// Keyframe editing rules: every result must also satisfy the server's grammar.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  click, clickEffect, deleteAt, exitAt, grammarError, linearDense, segments,
} from '../../web/lib/keyframes.js';

const kinds = (kfs) => kfs.map((k) => `${k.kind}@${k.t}`).join(' ');
const ok = (kfs) => { assert.equal(grammarError(kfs), null, kinds(kfs)); return kfs; };

test('first click is ENTER, later clicks are MOVE, a click on a keyframe moves it', () => {
  let kfs = ok(click([], 3, 10, 20));
  assert.equal(kinds(kfs), 'ENTER@3');
  kfs = ok(click(kfs, 23, 30, 40));
  assert.equal(kinds(kfs), 'ENTER@3 MOVE@23');
  kfs = ok(click(kfs, 23, 31.5, 41.25));
  assert.equal(kinds(kfs), 'ENTER@3 MOVE@23');
  assert.deepEqual([kfs[1].x, kfs[1].y], [31.5, 41.25]);
});

test('EXIT closes the segment; the next click after it is a new ENTER', () => {
  let kfs = click(click([], 0, 1, 1), 10, 2, 2);
  kfs = ok(exitAt(kfs, 15, 5, 5));
  assert.equal(kinds(kfs), 'ENTER@0 MOVE@10 EXIT@15');
  assert.equal(clickEffect(kfs, 20), 'ENTER');
  kfs = ok(click(kfs, 20, 3, 3));
  assert.equal(kinds(kfs), 'ENTER@0 MOVE@10 EXIT@15 ENTER@20');
  assert.equal(segments(kfs).length, 2);
});

test('EXIT on a MOVE turns it into the EXIT; EXIT on the ENTER makes a one-frame segment', () => {
  const kfs = click(click([], 0, 1, 1), 10, 2, 2);
  assert.equal(kinds(ok(exitAt(kfs, 10, 0, 0))), 'ENTER@0 EXIT@10');
  assert.equal(kinds(ok(exitAt(kfs, 0, 0, 0))), 'ENTER@0 EXIT@0 ENTER@10');
  assert.equal(exitAt(ok(exitAt(kfs, 10, 0, 0)), 30, 0, 0), null, 'occluded frame');
});

test('EXIT inside a segment splits it and keeps the later clicks', () => {
  let kfs = click(click(click([], 0, 1, 1), 10, 2, 2), 20, 3, 3);
  kfs = ok(exitAt(kfs, 30, 4, 4));
  kfs = ok(exitAt(kfs, 5, 9, 9));
  assert.equal(kinds(kfs), 'ENTER@0 EXIT@5 ENTER@10 MOVE@20 EXIT@30');
});

test('a click in an occluded gap joins the next segment', () => {
  let kfs = ok(exitAt(click([], 0, 1, 1), 5, 1, 1));
  kfs = ok(click(kfs, 20, 2, 2));
  kfs = ok(click(kfs, 12, 3, 3));
  assert.equal(kinds(kfs), 'ENTER@0 EXIT@5 ENTER@12 MOVE@20');
});

test('delete: MOVE goes, ENTER passes its role on, EXIT joins, one-frame segment goes', () => {
  const base = ok(click(exitAt(click(click([], 0, 1, 1), 10, 2, 2), 15, 5, 5), 20, 3, 3));
  assert.equal(kinds(ok(deleteAt(base, 10))), 'ENTER@0 EXIT@15 ENTER@20');
  assert.equal(kinds(ok(deleteAt(base, 0))), 'ENTER@10 EXIT@15 ENTER@20');
  assert.equal(kinds(ok(deleteAt(base, 15))), 'ENTER@0 MOVE@10 MOVE@20');
  assert.equal(kinds(ok(deleteAt(base, 20))), 'ENTER@0 MOVE@10 EXIT@15');
  const oneFrame = ok(exitAt(click([], 4, 1, 1), 4, 1, 1));
  assert.deepEqual(deleteAt(oneFrame, 4), []);
  assert.equal(kinds(ok(deleteAt(ok(exitAt(click([], 0, 1, 1), 9, 1, 1)), 0))), '');
  assert.equal(kinds(deleteAt(base, 7)), kinds(base), 'nothing at t=7');
});

test('random edit sequences always stay grammatical', () => {
  let seed = 42;
  const rand = (n) => { seed = (seed * 1103515245 + 12345) % 2 ** 31; return seed % n; };
  for (let run = 0; run < 300; run += 1) {
    let kfs = [];
    for (let i = 0; i < 25; i += 1) {
      const t = rand(30);
      const r = rand(3);
      if (r === 0) kfs = click(kfs, t, rand(100), rand(100));
      else if (r === 1) kfs = exitAt(kfs, t, 1, 1) ?? kfs;
      else kfs = deleteAt(kfs, t);
      ok(kfs);
    }
  }
});

test('linear dense track matches the server rules', () => {
  const kfs = ok(click(exitAt(click(click([], 2, 0, 0), 6, 8, 4), 8, 8, 4), 10, 1, 1));
  const { points, occluded } = linearDense(kfs, 12);
  assert.deepEqual(occluded, [true, true, false, false, false, false, false, false, false, true,
    false, false]);
  assert.deepEqual(points[4], [4, 2]);
  assert.deepEqual(points[7], [8, 4]);
  assert.equal(points[9], null);
  assert.deepEqual(points[11], [1, 1], 'held after the last keyframe of an open segment');
});
