// Editing the open video's tracks (stage 2: points) and objects (stage 1: boxes): view
// events and shortcuts become store edits, which sync.js saves. Whether a track may change
// here is the review's to say (review.js).

import { boxAt, boxFrames, missingFrames } from '../lib/boxes.js';

/** The object whose box at frame t holds the point (x, y), if any. */
export function objectAt(objects, t, x, y) {
  return objects.find((o) => {
    const b = boxAt(o.boxes, t)?.box;
    return b && x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3];
  }) ?? null;
}

/** The doc `delta` places after (or before) the one with `key`, wrapping around. */
export function relativeDoc(docs, key, delta) {
  if (!docs.length) return null;
  const i = docs.findIndex((d) => d.key === key);
  return docs[(i + delta + docs.length) % docs.length];
}

/** The first frame after t that needs a box, else the first one; undefined when none. */
export const nextDue = (missing, t) => missing.find((f) => f > t) ?? missing[0];

/** Boxes drawn and frames still due of object `o` in a video of `n` frames. */
export const boxInfo = (o, n, interval) => ({ drawn: boxFrames(o.boxes).length,
  due: missingFrames(o.boxes, n, interval).length });

export class Editing {
  /** `redraw`: the workspace's renderers (the canvas shows a box being drawn). */
  constructor({ store, sync, review, redraw }) {
    Object.assign(this, { store, sync, review, redraw });
    this.draftBox = null; // the box being dragged out, not yet an edit
  }

  // --- stage 2: points --------------------------------------------------------------------
  newTrack() {
    const { store } = this;
    if (this.review.readOnly || store.state.review) return;
    const obj = store.selected('object');
    const n = store.docs('track').length;
    store.addDoc('track', { tag: obj ? `${obj.label} ${n + 1}` : '', interpolation: 'assist',
      keyframes: [], state: 'draft', objectId: obj?.id ?? null, colorIndex: n });
    store.notify('NEW track: click the point where it first appears');
    store.setMode('points');
  }

  trackForEdit() {
    if (this.review.readOnly) return null;
    const tr = this.store.selected('track');
    if (!tr) this.store.notify('Press NEW to start a track first');
    return tr && this.review.editable(tr) ? tr : null;
  }

  click({ x, y }) {
    const { readOnly } = this.review;
    const tr = this.store.selected('track') ?? (readOnly ? null : this.newTrackNow());
    if (!tr || readOnly || !this.review.editable(tr)) return;
    this.store.edit('track', tr.key, { type: 'click', t: this.store.state.t, x, y });
  }

  newTrackNow() {
    this.newTrack();
    return this.store.selected('track');
  }

  exit() {
    const tr = this.trackForEdit();
    if (!tr) return;
    const { t } = this.store.state;
    const p = tr.points[t];
    this.store.edit('track', tr.key, { type: 'exit', t, x: p?.[0] ?? 0, y: p?.[1] ?? 0 });
  }

  deleteHere() {
    if (this.store.state.mode === 'objects') { this.deleteBox(); return; }
    this.deleteAt(this.store.state.t);
  }

  deleteAt(t) {
    const tr = this.trackForEdit();
    if (tr) this.store.edit('track', tr.key, { type: 'delete', t });
  }

  dragKey({ t, x, y, done }) {
    const tr = this.trackForEdit();
    if (!tr) return;
    if (done) this.store.edit('track', tr.key, { type: 'click', t, x, y });
    else this.store.setDrag(tr.key, { t, x, y });
  }

  /** A keyframe dragged along the timeline from frame `from` to `to`. */
  retime({ key, from, to }) {
    const { store } = this;
    const tr = store.doc('track', key);
    if (!tr || this.review.readOnly || !this.review.editable(tr)) return;
    store.select('track', key);
    if (store.edit('track', key, { type: 'retime', from, to })) store.seek(to);
  }

  toggleLinear() {
    const tr = this.trackForEdit();
    if (!tr) return;
    const interpolation = tr.interpolation === 'linear' ? 'assist' : 'linear';
    this.store.edit('track', tr.key, { type: 'interpolation', interpolation });
  }

  setTag(key, tag) {
    if (!this.review.readOnly && this.review.editable(this.store.doc('track', key))) {
      this.store.edit('track', key, { type: 'tag', tag });
    }
  }

  selectRelative(delta) {
    const { store } = this;
    const kind = store.state.mode === 'objects' ? 'object' : 'track';
    const doc = relativeDoc(store.docs(kind), store.state.selected[kind], delta);
    if (doc) store.select(kind, doc.key);
  }

  // --- stage 1: objects -------------------------------------------------------------------
  async newObject(label) {
    const { store } = this;
    const { project } = store.state;
    const count = store.docs('object').length;
    if (count >= project.max_objects) {
      store.notify(`This project allows at most ${project.max_objects} objects per video`);
      return;
    }
    const key = store.addDoc('object', { label: label || `object ${count + 1}`, boxes: {},
      colorIndex: count });
    store.setMode('objects');
    await this.sync.flush('object', key);
    store.notify('Drag on the frame to draw its box');
  }

  box({ box, done }) {
    const obj = this.store.selected('object');
    if (!obj) { this.store.notify('Create an object first (NEW object)'); return; }
    if (!done) {
      this.draftBox = { box: { box, drawn: true }, label: obj.label };
      this.redraw.canvas();
      return;
    }
    this.draftBox = null;
    this.store.edit('object', obj.key, { type: 'box', t: this.store.state.t, box });
  }

  pick({ x, y }) {
    const hit = objectAt(this.store.docs('object'), this.store.state.t, x, y);
    if (hit) this.store.select('object', hit.key);
  }

  deleteBox() {
    const obj = this.store.selected('object');
    if (obj) this.store.edit('object', obj.key, { type: 'unbox', t: this.store.state.t });
  }

  nextDueBox() {
    const obj = this.store.selected('object');
    const { video, project, t } = this.store.state;
    if (!obj) return;
    const target = nextDue(missingFrames(obj.boxes, video.n_frames, project.box_interval), t);
    if (target === undefined) this.store.notify('Every due frame of this object has a box');
    else this.store.seek(target);
  }
}
