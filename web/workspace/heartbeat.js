// The heartbeat of a held task: while its video is open and the user is active, a beat a
// minute keeps the task's lease (and counts that time as work). A beat the server refuses
// (403, 409: the task is no longer this user's) lets the task go; an offline beat is simply
// retried by the next. It stops when the workspace closes or the task is let go.

import { poll } from '../lib/poll.js';

export const HEARTBEAT_MS = 60_000;

/** Is a user whose last key or pointer input was at `lastInput` still at work at `now`? */
export const active = (lastInput, now) => now - lastInput < HEARTBEAT_MS;

export class Heartbeat {
  constructor({ store, api, timers = globalThis, now = () => Date.now() }) {
    Object.assign(this, { store, api, timers, now });
    this.beat = null;
    this.lastInput = 0;
    store.on('task', (s) => { if (!s.task) this.stop(); });
  }

  /** Keep the lease of task `taskId` while the user works. */
  start(taskId) {
    this.stop();
    this.noteInput();
    this.beat = poll(() => this.beatOnce(taskId), { every: HEARTBEAT_MS, timers: this.timers });
  }

  /** One beat; false once the task is no longer this user's (the poll stops). */
  async beatOnce(taskId) {
    if (!active(this.lastInput, this.now())) return true; // away: no beat this minute
    try {
      this.store.setTask(await this.api.heartbeat(taskId));
    } catch (err) {
      if (err.status !== 403 && err.status !== 409) return true; // offline: the next retries
      this.store.setTask(null); // which stops the beats
      this.store.notify(`Task ${taskId} is no longer yours: ${err.detail}`);
      return false;
    }
    return true;
  }

  stop() { this.beat?.cancel(); }

  noteInput() { this.lastInput = this.now(); }
}
