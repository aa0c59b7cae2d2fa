// lib/poll.js on fake timers: the interval, stopping when the check says so, backing off
// after failures (and back to the interval after a success), giving up, and cancelling.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { poll } from '../../../web/lib/poll.js';
import { fakeTimers } from '../fakes.mjs';

test('checks every interval until the check says stop', async () => {
  const timers = fakeTimers();
  const answers = [true, true, false];
  let calls = 0;
  const p = poll(async () => { calls += 1; return answers.shift(); }, { every: 100, timers });
  assert.equal(calls, 0); // the first check waits one interval
  for (let i = 0; i < 3; i += 1) await timers.fire();
  assert.equal(calls, 3);
  assert.deepEqual(timers.waits, [100, 100, 100]);
  assert.equal(timers.scheduled, 0);
  assert.equal(await p.done, 'stopped');
});

test('failures back off, doubling up to maxWait; a success resets the wait', async () => {
  const timers = fakeTimers();
  const answers = ['fail', 'fail', 'fail', 'fail', true, 'fail', false];
  const p = poll(async () => {
    const a = answers.shift();
    if (a === 'fail') throw new Error('offline');
    return a;
  }, { every: 100, maxWait: 500, timers });
  for (let i = 0; i < 7; i += 1) await timers.fire();
  assert.deepEqual(timers.waits, [100, 200, 400, 500, 500, 100, 200]);
  assert.equal(await p.done, 'stopped');
});

test('gives up after giveUpAfter failures in a row, rejecting with the last error', async () => {
  const timers = fakeTimers();
  let n = 0;
  const p = poll(async () => { n += 1; throw new Error(`failure ${n}`); },
    { every: 10, giveUpAfter: 3, timers });
  const givenUp = assert.rejects(p.done, /failure 3/);
  for (let i = 0; i < 3; i += 1) await timers.fire();
  assert.equal(timers.scheduled, 0);
  await givenUp;
});

test('cancel stops before the next check, also while a check is in flight', async () => {
  const timers = fakeTimers();
  let calls = 0;
  const p = poll(async () => { calls += 1; return true; }, { every: 10, timers });
  p.cancel();
  assert.equal(timers.scheduled, 0);
  assert.equal(await p.done, 'cancelled');
  assert.equal(calls, 0);

  let release;
  const q = poll(() => { calls += 1; return new Promise((r) => { release = r; }); },
    { every: 10, timers });
  const firing = timers.fire();
  q.cancel();
  release(true);
  await firing;
  assert.equal(timers.scheduled, 0); // the answer came after cancel: no further check
  assert.equal(await q.done, 'cancelled');
});
