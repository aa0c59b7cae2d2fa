// Stage-1 box interpolation and the shortcut table.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { boxAt, dueFrames, missingFrames, normalBox } from '../../web/lib/boxes.js';
import { actionFor, bindingOf, SHORTCUTS } from '../../web/lib/shortcuts.js';

test('boxes are interpolated between drawn frames and absent outside them', () => {
  const boxes = { 0: [0, 0, 10, 10], 30: [30, 0, 40, 20] };
  assert.deepEqual(boxAt(boxes, 15), { box: [15, 0, 25, 15], drawn: false });
  assert.deepEqual(boxAt(boxes, 30), { box: [30, 0, 40, 20], drawn: true });
  assert.equal(boxAt(boxes, 31), null);
  assert.deepEqual(dueFrames(61, 30), [0, 30, 60]);
  assert.deepEqual(dueFrames(50, 30), [0, 30, 49]);
  assert.deepEqual(missingFrames(boxes, 61, 30), [60]);
  assert.deepEqual(normalBox({ x: 50, y: -5 }, { x: 10, y: 20 }, 40, 30), [10, 0, 40, 20]);
});

test('key bindings: letters, shifted arrows, punctuation', () => {
  const ev = (key, extra = {}) => ({ key, shiftKey: false, ctrlKey: false, metaKey: false,
    ...extra });
  assert.equal(bindingOf(ev('D', { shiftKey: true })), 'Shift+D');
  assert.equal(actionFor(ev('ArrowRight', { shiftKey: true })), 'next-step');
  assert.equal(actionFor(ev('?', { shiftKey: true })), 'help');
  assert.equal(actionFor(ev('E')), 'exit', 'caps lock');
  assert.equal(actionFor(ev('e', { ctrlKey: true })), null);
  assert.equal(actionFor(ev('z', { ctrlKey: true })), 'undo');
  assert.equal(actionFor(ev('z', { metaKey: true })), 'undo', 'Cmd+Z on a Mac');
  assert.equal(actionFor(ev('Z', { ctrlKey: true, shiftKey: true })), 'redo');
  assert.equal(actionFor(ev('y', { ctrlKey: true })), 'redo');
  assert.equal(actionFor(ev('Delete', { shiftKey: true })), 'delete-doc');
  assert.equal(actionFor(ev('Delete')), 'delete');
  const bound = SHORTCUTS.flatMap((s) => s.keys);
  assert.equal(new Set(bound).size, bound.length, 'no key is bound twice');
});
