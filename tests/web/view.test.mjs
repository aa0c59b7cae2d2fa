// Coordinate mapping between canvas CSS pixels and image pixels.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { clampPan, fitBox, fitView, pan, toCanvas, toImage, zoomAt, zoomLevel }
  from '../../web/lib/view.js';

const close = (a, b) => assert.ok(Math.abs(a - b) < 1e-9, `${a} != ${b}`);

test('fit: the canvas box is the image, fractions map to fractions', () => {
  const box = fitBox(1000, 700, 320, 240);
  assert.deepEqual(box, { width: 933, height: 700 });
  const view = fitView(box.width, box.height, 320, 240);
  const p = toImage(view, box.width * 0.25, box.height * 0.75);
  close(p.x, 80);
  close(p.y, 180);
  close(toImage(view, 0, 0).x, 0);
  const c = toCanvas(view, 320, 240);
  close(c.y, 700);
});

test('zoom keeps the point under the cursor fixed and clamps to the limits', () => {
  const view = fitView(640, 480, 320, 240);
  const before = toImage(view, 100, 50);
  const zoomed = zoomAt(view, 4, 100, 50, 640, 480);
  const after = toImage(zoomed, 100, 50);
  close(after.x, before.x);
  close(after.y, before.y);
  assert.equal(zoomLevel(zoomed), 4);
  assert.equal(zoomLevel(zoomAt(view, 0.1, 0, 0, 640, 480)), 1);
  assert.equal(zoomLevel(zoomAt(view, 1000, 0, 0, 640, 480)), 32);
});

test('pan is clamped so the image always covers the canvas', () => {
  const view = zoomAt(fitView(640, 480, 320, 240), 2, 320, 240, 640, 480);
  const far = pan(view, 5000, 5000, 640, 480);
  assert.equal(far.ox, 0);
  assert.equal(far.oy, 0);
  const other = pan(view, -5000, -5000, 640, 480);
  assert.equal(other.ox, 640 - 1280);
  const fit = clampPan({ ...fitView(640, 480, 320, 240), ox: 50 }, 640, 480);
  assert.equal(fit.ox, 0);
});

test('pixel centres: pixel (col, row) is drawn around (col + 0.5, row + 0.5)', () => {
  const view = fitView(320 * 4, 240 * 4, 320, 240); // 4 canvas px per image px
  const centre = toImage(view, 10 * 4 + 2, 3 * 4 + 2);
  assert.deepEqual(centre, { x: 10.5, y: 3.5 });
});
