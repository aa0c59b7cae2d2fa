// Prefetch window, eviction and the frame cache driven by a fake loader.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { FrameCache } from '../../web/lib/frames.js';
import { cacheCapacity, evictions, prefetchOrder } from '../../web/lib/prefetch.js';

test('prefetch order: current frame first, ahead favoured, inside the video', () => {
  const order = prefetchOrder(10, 100, { ahead: 6, behind: 2 });
  assert.deepEqual(order, [10, 11, 12, 13, 9, 14, 15, 16, 8]);
  assert.deepEqual(prefetchOrder(0, 3, { ahead: 5, behind: 5 }), [0, 1, 2]);
  const back = prefetchOrder(50, 100, { ahead: 2, behind: 1, direction: -1 });
  assert.deepEqual(back, [50, 49, 48, 51], 'ties go ahead');
});

test('evictions drop the farthest frames', () => {
  assert.deepEqual(evictions([1, 2, 3], 2, 5), []);
  assert.deepEqual(evictions([0, 5, 9, 10, 11, 30], 10, 3).sort((a, b) => a - b), [0, 5, 30]);
  assert.equal(cacheCapacity(1920, 1080), 97);
  assert.equal(cacheCapacity(64, 48), 600);
});

test('frame cache fetches the window, aborts what leaves it, evicts beyond capacity', async () => {
  const started = [];
  const aborted = [];
  const resolvers = new Map();
  const load = (t, signal) => new Promise((resolve) => {
    started.push(t);
    resolvers.set(t, resolve);
    signal.addEventListener('abort', () => aborted.push(t));
  });
  const cache = new FrameCache({ load, nFrames: 1000, capacity: 8, concurrency: 3, ahead: 5,
    behind: 2 });
  cache.setFocus(100);
  assert.deepEqual(started, [100, 101, 102]);
  const image = { closed: false, close() { this.closed = true; } };
  resolvers.get(100)(image);
  await new Promise((r) => setTimeout(r, 0));
  assert.equal(cache.get(100), image);
  assert.equal(started.length, 4, 'a free slot is refilled');
  cache.setFocus(500);
  assert.ok(aborted.includes(101) && aborted.includes(102));
  const wanted = cache.request(900);
  assert.ok(started.includes(900), 'an explicit request is urgent');
  resolvers.get(900)({ close() {} });
  assert.ok(await wanted);
});
