// Edits as operations. The store applies them to the local copy and keeps the ones not yet
// saved; after a 409 they are replayed on the server's newer revision, so no click is lost.
// An operation that no longer applies there (e.g. EXIT on a frame now occluded) is skipped.
// `set` puts back the editable fields as a whole: what undo and redo send.

import { withBox, withoutBox } from './boxes.js';
import { click, deleteAt, exitAt, linearDense, retime } from './keyframes.js';

/** Apply one track op to {keyframes, tag, interpolation}; null when it does not apply. */
export function applyTrackOp(doc, op) {
  switch (op.type) {
    case 'click':
      return { ...doc, keyframes: click(doc.keyframes, op.t, op.x, op.y) };
    case 'exit': {
      const keyframes = exitAt(doc.keyframes, op.t, op.x, op.y);
      return keyframes ? { ...doc, keyframes } : null;
    }
    case 'delete':
      return doc.keyframes.some((kf) => kf.t === op.t)
        ? { ...doc, keyframes: deleteAt(doc.keyframes, op.t) } : null;
    case 'tag':
      return { ...doc, tag: op.tag };
    case 'interpolation':
      return { ...doc, interpolation: op.interpolation };
    case 'retime': {
      const keyframes = retime(doc.keyframes, op.from, op.to);
      return keyframes ? { ...doc, keyframes } : null;
    }
    case 'set': // undo and redo: the fields as they were
      return { ...doc, ...op.fields };
    default:
      throw new Error(`unknown track op ${op.type}`);
  }
}

/** Apply one object op to {label, boxes}; null when it does not apply. */
export function applyObjectOp(doc, op) {
  switch (op.type) {
    case 'box':
      return { ...doc, boxes: withBox(doc.boxes, op.t, op.box) };
    case 'unbox':
      return doc.boxes[op.t] ? { ...doc, boxes: withoutBox(doc.boxes, op.t) } : null;
    case 'label':
      return { ...doc, label: op.label };
    case 'set':
      return { ...doc, ...op.fields };
    default:
      throw new Error(`unknown object op ${op.type}`);
  }
}

/** Replay `ops` on `doc` with `apply`: {doc, skipped} (the ops that no longer applied). */
export function replay(apply, doc, ops) {
  let out = doc;
  const skipped = [];
  for (const op of ops) {
    const next = apply(out, op);
    if (next === null) skipped.push(op);
    else out = next;
  }
  return { doc: out, skipped };
}

/** Per-kind adapters used by the store and the saver. */
export const KINDS = {
  track: {
    apply: applyTrackOp,
    fromServer: (s) => ({
      id: s.id, revision: s.revision, keyframes: s.keyframes, tag: s.tag,
      interpolation: s.interpolation, state: s.state, objectId: s.object_id,
      points: s.points, occluded: s.occluded, method: s.method, note: s.note,
    }),
    body: (d) => ({ keyframes: d.keyframes, tag: d.tag, interpolation: d.interpolation }),
    fields: (d) => ({ keyframes: d.keyframes, tag: d.tag, interpolation: d.interpolation }),
    createBody: (d) => ({ keyframes: d.keyframes, tag: d.tag, interpolation: d.interpolation,
      object_id: d.objectId ?? null }),
    derive: (d, nFrames) => ({ ...d, ...linearDense(d.keyframes, nFrames), previewFrom: 'local' }),
  },
  object: {
    apply: applyObjectOp,
    fromServer: (s) => ({ id: s.id, revision: s.revision, label: s.label, boxes: s.boxes }),
    body: (d) => ({ label: d.label, boxes: d.boxes }),
    fields: (d) => ({ label: d.label, boxes: d.boxes }),
    createBody: (d) => ({ label: d.label, boxes: d.boxes }),
    derive: (d) => d,
  },
};

