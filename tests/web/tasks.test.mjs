// tasks.js: where a task is opened, and claiming one against a fake API.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Store } from '../../web/store.js';
import { Tasks, taskHash } from '../../web/tasks.js';

test('a task opens its video, a review task the review of its track', () => {
  assert.equal(taskHash({ kind: 'points', video_id: 3 }), '#/videos/3');
  assert.equal(taskHash({ kind: 'review', video_id: 3, track_id: 8 }), '#/videos/3/review/8');
});

test('next claims a task and opens it; none is said', async () => {
  const store = new Store();
  const gone = [];
  const answers = [{ id: 1, kind: 'review', video_id: 3, track_id: 8 }, null];
  const tasks = new Tasks({ store, api: { nextTask: async () => answers.shift() },
    go: (hash) => gone.push(hash) });
  await tasks.next('review');
  assert.equal(store.state.task.id, 1);
  assert.deepEqual(gone, ['#/videos/3/review/8']);
  await tasks.next('double');
  assert.equal(store.state.notice, 'No double-annotation task for you now');
});
