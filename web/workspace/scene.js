// What the annotation views draw, computed from the state alone (pure functions): the
// frame view's scene (tracks and objects with their colours, labels and boxes at frame t,
// the review's overlay) and the track and object list's items.

import { boxAt } from '../lib/boxes.js';
import { colorOf } from '../lib/dom.js';

/** Object id -> label. */
const labelsOf = (objects) => new Map(objects.map((o) => [o.id, o.label]));

/** The frame view's scene. `extra`: image (the frame shown), readOnly, draftBox. */
export function sceneOf(state, { image, readOnly, draftBox }) {
  const { video, t, mode, display, selected, review, docs } = state;
  const labels = labelsOf(docs.object);
  return {
    image, width: video.width, height: video.height, t, mode, display, readOnly, draftBox,
    tracks: docs.track.map((tr) => ({ ...tr, color: colorOf(tr.colorIndex ?? 0),
      selected: tr.key === selected.track, label: tr.tag || labels.get(tr.objectId) || '' })),
    objects: docs.object.map((o) => ({ ...o, color: colorOf(o.colorIndex ?? 0),
      selected: o.key === selected.object, box: boxAt(o.boxes, t) })),
    compare: review?.previous ?? null,
  };
}

/** The tracks as the list shows them: each with its object's label. */
export function listTracks(docs) {
  const labels = labelsOf(docs.object);
  return docs.track.map((tr) => ({ ...tr, objectLabel: labels.get(tr.objectId) }));
}
