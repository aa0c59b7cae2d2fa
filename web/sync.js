// Autosave: every edit is stored within a second, one request per doc at a time.
//
// A 409 (someone saved a newer revision) fetches that revision, replays the ops not yet
// saved on it (store.docRebased) and saves again on the new base: no click is lost, and the
// other session's edit is kept too. Network errors retry with backoff. Assist previews for
// the dense track are requested here as well, so the saved result and previews both arrive
// from the server.

import { KINDS } from './lib/ops.js';

export class Sync {
  constructor({ store, api, delay = 350, retry = 2000, timers = globalThis }) {
    Object.assign(this, { store, api, delay, retry, timers });
    this.timers = timers;
    this.busy = new Set();
    this.waiting = new Map();
    this.previews = new Map();
    store.on('edit', (_, { kind, key }) => this.schedule(kind, key, this.delay));
    store.on('drag', (_, { key }) => this.preview(key, 80));
  }

  id(kind, key) { return `${kind}:${key}`; }

  schedule(kind, key, wait) {
    const id = this.id(kind, key);
    this.timers.clearTimeout(this.waiting.get(id));
    this.waiting.set(id, this.timers.setTimeout(() => {
      this.waiting.delete(id);
      this.flush(kind, key);
    }, wait));
    if (kind === 'track') this.preview(key, 0);
  }

  /** Save now if anything is pending; resolves when this attempt is over. */
  async flush(kind, key) {
    const id = this.id(kind, key);
    const doc = this.store.doc(kind, key);
    if (!doc || this.busy.has(id)) return;
    // A reviewer's correction is sent with the verdict (POST .../review), never autosaved.
    if (kind === 'track' && doc.id !== null && doc.id === this.store.state.review?.trackId) return;
    // Nothing to store; a NEW track is created on its first click, an object at once.
    if (doc.pending.length === 0 && (doc.id !== null || kind === 'track')) return;
    const n = doc.pending.length;
    const adapter = KINDS[kind];
    this.busy.add(id);
    this.store.docSaving(kind, key);
    let again = 0;
    try {
      const vid = this.store.state.video.id;
      const saved = doc.id === null
        ? await this.create(kind, vid, adapter.createBody(doc))
        : await this.update(kind, doc.id, { ...adapter.body(doc), base_revision: doc.revision });
      this.store.docSaved(kind, key, saved, n);
      if (this.store.doc(kind, key)?.pending.length) again = this.delay;
    } catch (err) {
      if (err.status === 409 && doc.id !== null) {
        const server = await this.fetchOne(kind, doc.id).catch(() => null);
        if (server) this.store.docRebased(kind, key, server);
        again = server ? 1 : this.retry;
      } else if (err.status === 422 || err.status === 403) {
        this.store.docFailed(kind, key, err.detail);
      } else {
        this.store.docFailed(kind, key, `${err.detail ?? err.message}; retrying`);
        again = this.retry;
      }
    } finally {
      this.busy.delete(id);
    }
    if (again) this.schedule(kind, key, again);
  }

  create(kind, vid, body) {
    return kind === 'track' ? this.api.createTrack(vid, body) : this.api.createObject(vid, body);
  }

  update(kind, id, body) {
    return kind === 'track' ? this.api.updateTrack(id, body) : this.api.updateObject(id, body);
  }

  async fetchOne(kind, id) {
    if (kind === 'track') return this.api.track(id);
    const all = await this.api.objects(this.store.state.video.id);
    return all.find((o) => o.id === id) ?? null;
  }

  /** Ask the server for the dense track of the current (or dragged) keyframes. */
  preview(key, wait) {
    const pending = this.previews.get(key);
    if (pending?.timer) return;
    const run = async () => {
      const entry = this.previews.get(key) ?? {};
      entry.timer = null;
      const doc = this.store.doc('track', key);
      if (!doc || !doc.keyframes.length) return;
      entry.ctrl?.abort();
      entry.ctrl = new AbortController();
      this.previews.set(key, entry);
      const keyframes = doc.drag
        ? doc.keyframes.map((kf) => (kf.t === doc.drag.t ? { ...kf, ...doc.drag } : kf))
        : doc.keyframes;
      const seq = doc.seq;
      try {
        const out = await this.api.interpolate(this.store.state.video.id,
          { keyframes, interpolation: doc.interpolation }, { signal: entry.ctrl.signal });
        this.store.setPreview(key, seq, out.points, out.occluded);
      } catch {
        // A preview is best effort: the local linear preview stays, the save reports errors.
      }
    };
    const entry = this.previews.get(key) ?? {};
    entry.timer = this.timers.setTimeout(run, wait);
    this.previews.set(key, entry);
  }

  /** Save everything pending now (before leaving the page). */
  async flushAll() {
    for (const kind of ['track', 'object']) {
      for (const doc of this.store.docs(kind)) await this.flush(kind, doc.key);
    }
  }
}
