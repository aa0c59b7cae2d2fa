// The pure parts of web/workspace/: playback timing and keyframe jumps, hint targets, what
// a review allows and says, picking and cycling docs, due boxes, the deletion question, and
// the scene and list the views draw.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Store } from '../../../web/store.js';
import { boxInfo, nextDue, objectAt, relativeDoc } from '../../../web/workspace/editing.js';
import { hintTarget } from '../../../web/workspace/hints.js';
import { adjacentKeyframe, frameInterval } from '../../../web/workspace/playback.js';
import { Review, authorOf, isReadOnly, previousRevision, verdictOutcome, withComment }
  from '../../../web/workspace/review.js';
import { listTracks, sceneOf } from '../../../web/workspace/scene.js';
import { EDIT_NAMES, objectDeletionQuestion } from '../../../web/workspace/undo.js';

test('playback: the frame interval and the keyframe before or after a frame', () => {
  assert.equal(frameInterval(25, 1), 40);
  assert.equal(frameInterval(0, 2), 20); // unknown fps plays at 25
  const kfs = [{ t: 30 }, { t: 5 }, { t: 12 }, { t: 12 }];
  assert.equal(adjacentKeyframe(kfs, 12, 1), 30);
  assert.equal(adjacentKeyframe(kfs, 12, -1), 5);
  assert.equal(adjacentKeyframe(kfs, 30, 1), undefined);
  assert.equal(adjacentKeyframe([], 3, -1), undefined);
});

test('hints: the next click, and the first EXIT from t on (else the first)', () => {
  const hints = { next_click: 8, exits: [4, 20] };
  assert.equal(hintTarget(hints, 'next', 0), 8);
  assert.equal(hintTarget(hints, 'exit', 5), 20);
  assert.equal(hintTarget(hints, 'exit', 21), 4);
  assert.equal(hintTarget({ next_click: null, exits: [] }, 'next', 0), null);
  assert.equal(hintTarget({ next_click: null, exits: [] }, 'exit', 0), null);
});

test('review: read-only unless correcting; the last round and its author', () => {
  assert.equal(isReadOnly(null), false);
  assert.equal(isReadOnly({ correcting: false }), true);
  assert.equal(isReadOnly({ correcting: true }), false);
  const revisions = [{ revision: 1, author_id: 2 }, { revision: 3, author_id: null }];
  assert.equal(previousRevision([], revisions), null);
  assert.equal(previousRevision([{ number: 1, start_revision: null }], revisions), null);
  const last = previousRevision([{ number: 1, start_revision: 1 },
    { number: 2, start_revision: 3 }], revisions);
  assert.deepEqual(last, { round: { number: 2, start_revision: 3 }, previous: revisions[1] });
  assert.equal(authorOf(revisions[0], [{ user_id: 2, username: 'ann' }]), 'ann');
  assert.equal(authorOf(revisions[0], []), 'user 2');
  assert.equal(authorOf(revisions[1], []), 'an import');
  assert.equal(verdictOutcome('agree', null), 'Agreed: track accepted');
  assert.equal(verdictOutcome('correct', 3), 'Corrected: round 3 goes to another reviewer');
  assert.deepEqual(withComment([{ t: 1, id: 5 }, { t: 4, id: 2 }], { t: 1, id: 6 })
    .map((c) => c.id), [5, 6, 2]);
});

test('review: which track may be edited', () => {
  const store = new Store();
  const notices = [];
  store.on('notice', (s) => notices.push(s.notice));
  const review = new Review({ store });
  assert.equal(review.editable({ id: 1, state: 'draft' }), true);
  assert.equal(review.editable({ id: 1, state: 'in_review' }), false);
  assert.deepEqual(notices, ['Track 1 is in review: only its reviewer changes it now']);
  store.setReview({ trackId: 1, correcting: false });
  assert.equal(review.readOnly, true);
  assert.equal(review.editable({ id: 1 }), false);
  store.setReview({ trackId: 1, correcting: true });
  assert.equal(review.editable({ id: 1 }), true);
  assert.equal(review.editable({ id: 2 }), false);
});

test('editing: the object under a point, cycling the list, the next due box', () => {
  const objects = [{ key: 1, boxes: { 0: [0, 0, 10, 10] } },
    { key: 2, boxes: { 0: [20, 20, 30, 30], 10: [40, 40, 50, 50] } }];
  assert.equal(objectAt(objects, 0, 5, 5).key, 1);
  assert.equal(objectAt(objects, 5, 35, 35).key, 2); // the box interpolated at t = 5
  assert.equal(objectAt(objects, 0, 15, 15), null);
  const docs = [{ key: 'a' }, { key: 'b' }, { key: 'c' }];
  assert.equal(relativeDoc(docs, 'c', 1).key, 'a');
  assert.equal(relativeDoc(docs, 'a', -1).key, 'c');
  assert.equal(relativeDoc(docs, null, 1).key, 'a'); // none selected: the first
  assert.equal(relativeDoc([], 'a', 1), null);
  assert.equal(nextDue([0, 10, 20], 10), 20);
  assert.equal(nextDue([0, 10, 20], 25), 0);
  assert.equal(nextDue([], 3), undefined);
  assert.deepEqual(boxInfo(objects[1], 21, 10), { drawn: 2, due: 1 });
});

test('undo: the question before deleting an object, and the names of edits', () => {
  assert.equal(objectDeletionQuestion('ball', []), null);
  assert.equal(objectDeletionQuestion('ball', [{ state: 'draft' }, { state: 'accepted' }]),
    'Delete ball and its 2 track(s), 1 of them reviewed?');
  assert.equal(EDIT_NAMES.retime, 'keyframe move');
});

test('scene and list: colours, labels, selection and the box at t', () => {
  const store = new Store();
  store.openVideo({ id: 1, n_frames: 20, width: 64, height: 48 }, {});
  store.setDocs('object', [{ id: 9, label: 'ball', boxes: { 0: [0, 0, 4, 4] } }]);
  store.setDocs('track', [
    { id: 1, object_id: 9, tag: '', keyframes: [], interpolation: 'linear', revision: 1,
      points: [], occluded: [] },
    { id: 2, object_id: null, tag: 'mine', keyframes: [], interpolation: 'linear',
      revision: 1, points: [], occluded: [] }]);
  const scene = sceneOf(store.state, { image: 'img', readOnly: false, draftBox: null });
  assert.equal(scene.width, 64);
  assert.deepEqual(scene.tracks.map((t) => [t.label, t.selected]), [['ball', true],
    ['mine', false]]);
  assert.notEqual(scene.tracks[0].color, scene.tracks[1].color);
  assert.deepEqual(scene.objects[0].box, { box: [0, 0, 4, 4], drawn: true });
  assert.equal(scene.compare, null);
  assert.deepEqual(listTracks(store.state.docs).map((t) => t.objectLabel), ['ball', undefined]);
});
