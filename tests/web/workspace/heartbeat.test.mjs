// workspace/heartbeat.js on fake timers and a fake clock: beats while the user is active,
// skips the minutes they are away, lets a refused task go, retries an offline beat, and
// stops when the task is let go elsewhere.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ApiError } from '../../../web/api.js';
import { Store } from '../../../web/store.js';
import { HEARTBEAT_MS, Heartbeat, active } from '../../../web/workspace/heartbeat.js';
import { fakeTimers } from '../fakes.mjs';

function setup(answers) {
  const store = new Store();
  const clock = { now: 0 };
  const beats = [];
  const api = {
    async heartbeat(id) {
      beats.push(id);
      const answer = answers.shift();
      if (answer instanceof Error) throw answer;
      return { id, lease: beats.length };
    },
  };
  const timers = fakeTimers();
  const heartbeat = new Heartbeat({ store, api, timers, now: () => clock.now });
  store.setTask({ id: 4 });
  return { store, clock, beats, timers, heartbeat };
}

test('active: input within the last beat interval', () => {
  assert.equal(active(0, HEARTBEAT_MS - 1), true);
  assert.equal(active(0, HEARTBEAT_MS), false);
});

test('beats every minute while the user works, not while away', async () => {
  const { store, clock, beats, timers, heartbeat } = setup([]);
  heartbeat.start(4);
  clock.now = HEARTBEAT_MS / 2;
  await timers.fire();
  assert.deepEqual(beats, [4]);
  assert.equal(store.state.task.lease, 1);
  clock.now = 3 * HEARTBEAT_MS; // no input for two minutes
  await timers.fire();
  assert.deepEqual(beats, [4]);
  heartbeat.noteInput();
  await timers.fire();
  assert.deepEqual(beats, [4, 4]);
  assert.deepEqual(timers.waits, [HEARTBEAT_MS, HEARTBEAT_MS, HEARTBEAT_MS, HEARTBEAT_MS]);
});

test('a refused beat lets the task go; an offline one is retried', async () => {
  const { store, beats, timers, heartbeat } = setup([new TypeError('Failed to fetch'),
    new ApiError(409, 'the lease expired')]);
  const notices = [];
  store.on('notice', (s) => notices.push(s.notice));
  heartbeat.start(4);
  await timers.fire();
  assert.equal(store.state.task.id, 4);
  await timers.fire();
  assert.deepEqual(beats, [4, 4]);
  assert.equal(store.state.task, null);
  assert.deepEqual(notices, ['Task 4 is no longer yours: the lease expired']);
  assert.equal(timers.scheduled, 0);
});

test('letting the task go stops the beats', () => {
  const { store, timers, heartbeat } = setup([]);
  heartbeat.start(4);
  store.setTask(null);
  assert.equal(timers.scheduled, 0);
});
