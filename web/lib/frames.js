// Decoded frames by index: a bounded cache with prioritised prefetch around the focus.
//
// `load(t, signal)` returns a decoded image (an ImageBitmap in the browser); it is injected
// so node tests can drive the cache with a fake. Requests for frames that leave the window
// are aborted; evicted bitmaps are closed.

import { evictions, prefetchOrder } from './prefetch.js';

export class FrameCache {
  constructor({ load, nFrames, capacity = 120, concurrency = 6, ahead = 30, behind = 10 }) {
    this.load = load;
    this.nFrames = nFrames;
    this.capacity = capacity;
    this.concurrency = concurrency;
    this.window = { ahead: Math.min(ahead, capacity - behind - 1), behind };
    this.images = new Map();
    this.inflight = new Map();
    this.waiters = new Map();
    this.focus = 0;
    this.direction = 1;
    this.listeners = [];
    this.closed = false;
  }

  onLoaded(fn) { this.listeners.push(fn); }

  get(t) { return this.images.get(t) ?? null; }

  has(t) { return this.images.has(t); }

  /** Resolve with frame t as soon as it is decoded (fetching it first if needed). */
  request(t) {
    if (this.images.has(t)) return Promise.resolve(this.images.get(t));
    const p = new Promise((resolve, reject) => {
      const list = this.waiters.get(t) ?? [];
      list.push({ resolve, reject });
      this.waiters.set(t, list);
    });
    this.pump(t);
    return p;
  }

  /** Move the focus (the current frame) and fetch the neighbourhood around it. */
  setFocus(t, direction = this.direction) {
    this.focus = t;
    this.direction = direction >= 0 ? 1 : -1;
    const wanted = new Set(this.wanted());
    for (const [f, ctrl] of this.inflight) {
      if (!wanted.has(f) && !this.waiters.has(f)) {
        ctrl.abort();
        this.inflight.delete(f);
      }
    }
    this.pump();
  }

  wanted() {
    return prefetchOrder(this.focus, this.nFrames, { ...this.window, direction: this.direction });
  }

  pump(urgent = null) {
    if (this.closed) return;
    const order = urgent === null ? this.wanted() : [urgent, ...this.wanted()];
    for (const t of order) {
      if (this.inflight.size >= this.concurrency && t !== urgent) break;
      if (!this.images.has(t) && !this.inflight.has(t)) this.fetch(t);
    }
  }

  fetch(t) {
    const ctrl = new AbortController();
    this.inflight.set(t, ctrl);
    this.load(t, ctrl.signal).then((image) => {
      if (this.inflight.get(t) !== ctrl || this.closed) {
        image?.close?.();
        return;
      }
      this.inflight.delete(t);
      this.images.set(t, image);
      this.evict();
      for (const w of this.waiters.get(t) ?? []) w.resolve(image);
      this.waiters.delete(t);
      for (const fn of this.listeners) fn(t, image);
      this.pump();
    }, (err) => {
      if (this.inflight.get(t) === ctrl) this.inflight.delete(t);
      if (err?.name === 'AbortError') return;
      for (const w of this.waiters.get(t) ?? []) w.reject(err);
      this.waiters.delete(t);
    });
  }

  evict() {
    for (const t of evictions([...this.images.keys()], this.focus, this.capacity)) {
      this.images.get(t)?.close?.();
      this.images.delete(t);
    }
  }

  /** Cached frames as [start, end] runs, for drawing the cache on the scrubber. */
  cachedRuns() {
    const frames = [...this.images.keys()].sort((a, b) => a - b);
    const runs = [];
    for (const f of frames) {
      const last = runs[runs.length - 1];
      if (last && last[1] === f - 1) last[1] = f;
      else runs.push([f, f]);
    }
    return runs;
  }

  close() {
    this.closed = true;
    for (const ctrl of this.inflight.values()) ctrl.abort();
    for (const image of this.images.values()) image?.close?.();
    this.images.clear();
    this.inflight.clear();
  }
}
