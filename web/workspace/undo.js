// Deleting, restoring, undo and redo. Deleting a track or an object goes through the API at
// once and becomes a step of the undo history; undo restores it (a lead also sees the
// video's deleted tracks and objects, to restore them). Undoing or redoing an edit makes a
// new edit of the fields it changed, saved like any other.

import { errorText } from '../api.js';

// What an undo or redo notice calls each kind of edit.
export const EDIT_NAMES = { click: 'keyframe', exit: 'EXIT', delete: 'keyframe deletion',
  tag: 'tag', interpolation: 'interpolation', retime: 'keyframe move', box: 'box',
  unbox: 'box deletion', label: 'label' };

/** The question asked before deleting object `label` with its `tracks` (none: no question). */
export function objectDeletionQuestion(label, tracks) {
  if (!tracks.length) return null;
  const reviewed = tracks.filter((t) => t.state !== 'draft').length;
  return `Delete ${label} and its ${tracks.length} track(s)`
    + `${reviewed ? `, ${reviewed} of them reviewed` : ''}?`;
}

export class Undo {
  /** `redraw`: the workspace's renderers (the lists show what can be restored). */
  constructor({ store, api, sync, review, redraw }) {
    Object.assign(this, { store, api, sync, review, redraw });
    this.deleted = { track: [], object: [] }; // a lead's view of what can be restored
  }

  /** Delete the selected track (asking again once it has been reviewed); undo restores it. */
  async deleteTrack() {
    const { store } = this;
    // Not trackForEdit: a lead may delete a track in review (the server says who may).
    const tr = store.selected('track');
    if (!tr) { store.notify('Select a track to delete'); return; }
    if (this.review.readOnly || store.state.review) return;
    if (tr.state !== 'draft' && !window.confirm(`Track ${tr.id} is ${tr.state.replace('_', ' ')}`
      + ': it has been reviewed. Delete it anyway? (a lead can restore it)')) return;
    await this.sync.flush('track', tr.key);
    const doc = store.doc('track', tr.key);
    if (doc.id === null) { store.removeDoc('track', doc.key); return; } // never stored
    try {
      await this.api.deleteTrack(doc.id);
    } catch (err) {
      store.notify(errorText(err));
      return;
    }
    store.removeDoc('track', doc.key);
    store.record({ type: 'delete', kind: 'track', key: doc.key, id: doc.id, doc });
    store.notify(`Track ${doc.id} deleted (Ctrl+Z brings it back)`);
    await this.loadDeleted();
  }

  /** Delete the selected object and its tracks (asking again when it has tracks). */
  async deleteObject() {
    const { store } = this;
    const obj = store.selected('object');
    if (!obj || this.review.readOnly) { store.notify('Select an object to delete'); return; }
    const tracks = store.docs('track').filter((t) => obj.id !== null && t.objectId === obj.id);
    const question = objectDeletionQuestion(obj.label, tracks);
    if (question && !window.confirm(question)) return;
    for (const t of tracks) await this.sync.flush('track', t.key);
    await this.sync.flush('object', obj.key);
    try {
      await this.api.deleteObject(obj.id);
    } catch (err) {
      store.notify(errorText(err));
      return;
    }
    const gone = this.removeObject(obj.key);
    store.record({ type: 'delete', kind: 'object', key: obj.key, id: obj.id, ...gone });
    store.notify(`${obj.label} deleted (Ctrl+Z brings it back)`);
    await this.loadDeleted();
  }

  removeObject(key) {
    const doc = this.store.removeDoc('object', key);
    const tracks = this.store.docs('track').filter((t) => t.objectId === doc.id)
      .map((t) => this.store.removeDoc('track', t.key));
    return { doc, tracks };
  }

  /** A lead sees the video's deleted tracks and objects, to restore them. */
  async loadDeleted() {
    const { video, project } = this.store.state;
    if (project?.role !== 'lead') { this.deleted = { track: [], object: [] }; return; }
    const [track, object] = await Promise.all([this.api.tracks(video.id, { deleted: true }),
      this.api.objects(video.id, { deleted: true })]).catch(() => [[], []]);
    this.deleted = { track, object };
    this.redraw.lists();
  }

  async restoreDeleted({ kind, id }) {
    const { store, api } = this;
    try {
      if (kind === 'track') store.addServerDoc('track', await api.restoreTrack(id));
      else {
        store.addServerDoc('object', await api.restoreObject(id));
        const here = new Set(store.docs('track').map((d) => d.id));
        for (const t of await api.tracks(store.state.video.id)) {
          if (!here.has(t.id)) store.addServerDoc('track', t); // back with the object
        }
      }
      store.notify(`${kind} ${id} is back`);
    } catch (err) {
      store.notify(errorText(err));
    }
    await this.loadDeleted();
  }

  undo() { return this.travel(this.store.history.undo(), 'before'); }

  redo() { return this.travel(this.store.history.redo(), 'after'); }

  /** Take the `side` ('before' to undo, 'after' to redo) of a history step: an edit becomes a
   * new saved edit; a deletion is restored or made again through the API. */
  async travel(step, side) {
    const { store } = this;
    const verb = side === 'before' ? 'Undone' : 'Redone';
    if (!step) { store.notify(`Nothing to ${verb === 'Undone' ? 'undo' : 'redo'}`); return; }
    const back = () => (side === 'before' ? store.history.redo() : store.history.undo());
    let done = false;
    try {
      done = step.type === 'edit' ? this.travelEdit(step, side)
        : await this.travelDelete(step, side === 'before');
    } catch (err) {
      store.notify(errorText(err));
    }
    if (!done) back();
    else if (step.type === 'edit') store.notify(`${verb}: ${EDIT_NAMES[step.op] ?? step.op}`);
    else await this.loadDeleted();
    store.emit('history');
  }

  travelEdit(step, side) {
    const { store } = this;
    const doc = store.doc(step.kind, step.key);
    if (!doc) { store.notify(`That ${step.kind} is not here any more`); return false; }
    if (this.review.readOnly || (step.kind === 'track' && !this.review.editable(doc))) return false;
    store.select(step.kind, step.key);
    return store.edit(step.kind, step.key, { type: 'set', fields: step[side] }, { record: false });
  }

  async travelDelete(step, restore) {
    const { store, api } = this;
    const { kind, id } = step;
    if (!restore) {
      await (kind === 'track' ? api.deleteTrack(id) : api.deleteObject(id));
      if (kind === 'track') store.removeDoc('track', step.key);
      else Object.assign(step, this.removeObject(step.key));
      store.notify(`Redone: ${kind} ${id} deleted`);
      return true;
    }
    if (kind === 'track') {
      store.reinsertDoc('track', step.doc, await api.restoreTrack(id));
    } else {
      store.reinsertDoc('object', step.doc, await api.restoreObject(id));
      for (const t of step.tracks) store.reinsertDoc('track', t, await api.track(t.id));
    }
    store.select(kind, step.key);
    store.notify(`Undone: ${kind} ${id} is back`);
    return true;
  }
}
