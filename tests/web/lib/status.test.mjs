// lib/status.js: which job statuses are still running, which video statuses have ended.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { jobRunning, settled } from '../../../web/lib/status.js';

test('a job runs while queued or running, and has ended once done or failed', () => {
  assert.deepEqual(['queued', 'running', 'done', 'failed'].map(jobRunning),
    [true, true, false, false]);
});

test('a video\'s ingest or flow is settled once ready or failed', () => {
  assert.deepEqual(['queued', 'running', 'ready', 'failed'].map(settled),
    [false, false, true, true]);
});
