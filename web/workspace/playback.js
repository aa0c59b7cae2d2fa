// Frames and playback of the open video: the frame cache (prefetching around the current
// frame in the direction of travel), the frame on the canvas, play at the video's rate
// times the speed (a frame is shown only once it has arrived), stepping and jumping from
// keyframe to keyframe.

import { FrameCache } from '../lib/frames.js';
import { keyframeTimes } from '../lib/keyframes.js';
import { cacheCapacity } from '../lib/prefetch.js';

/** Milliseconds between frames at `fps` (25 when unknown) times `speed`. */
export const frameInterval = (fps, speed) => 1000 / ((fps || 25) * speed);

/** The keyframe after (direction > 0) or before frame t, or undefined. */
export function adjacentKeyframe(keyframes, t, direction) {
  const times = keyframeTimes(keyframes);
  return direction > 0 ? times.find((f) => f > t) : [...times].reverse().find((f) => f < t);
}

export class Playback {
  /** `redraw`: the workspace's renderers (canvas, player, timeline, info, cache). */
  constructor({ store, api, redraw }) {
    Object.assign(this, { store, api, redraw });
    this.frames = null;
    this.image = null; // the frame on the canvas (the last one that arrived)
    this.playTimer = null;
  }

  /** A frame cache for `video`; the canvas shows each frame as it arrives. */
  load(video) {
    this.frames = new FrameCache({
      load: (t, signal) => this.api.frame(video.id, t, { signal }),
      nFrames: video.n_frames, capacity: cacheCapacity(video.width, video.height),
    });
    this.frames.onLoaded((t) => {
      if (t === this.store.state.t) this.showFrame();
      this.redraw.cache();
    });
  }

  close() {
    this.stop();
    this.frames?.close();
    this.frames = null;
    this.image = null;
  }

  /** The current frame changed: prefetch around it and redraw what shows it. */
  onFrame() {
    if (!this.frames) return;
    const { t, direction } = this.store.state;
    this.frames.setFocus(t, direction);
    this.showFrame();
    this.redraw.player();
    this.redraw.timeline();
    this.redraw.info();
    this.redraw.cache();
  }

  showFrame() {
    const img = this.frames?.get(this.store.state.t);
    if (img) this.image = img; // otherwise keep the last frame until this one arrives
    this.redraw.canvas();
  }

  step(delta) { this.store.seek(this.store.state.t + delta); }

  toggle() {
    if (this.store.state.playing) this.stop();
    else this.start();
  }

  start() {
    const { store } = this;
    const { video } = store.state;
    if (!video) return;
    if (store.state.t >= video.n_frames - 1) store.seek(0);
    store.setPlaying(true);
    let last = performance.now();
    const tick = (now) => {
      if (!store.state.playing) return;
      const next = store.state.t + 1;
      if (now - last >= frameInterval(video.fps, store.state.speed) && this.frames.has(next)) {
        last = now;
        store.seek(next);
        if (next >= video.n_frames - 1) { this.stop(); return; }
      }
      this.playTimer = requestAnimationFrame(tick);
    };
    this.playTimer = requestAnimationFrame(tick);
  }

  stop() {
    if (this.playTimer !== null) cancelAnimationFrame(this.playTimer);
    if (this.store.state.playing) this.store.setPlaying(false);
  }

  jumpKeyframe(direction) {
    const tr = this.store.selected('track');
    if (!tr) return;
    const target = adjacentKeyframe(tr.keyframes, this.store.state.t, direction);
    if (target !== undefined) this.store.seek(target);
  }
}
