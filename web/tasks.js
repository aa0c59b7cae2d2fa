// The workflow task this session holds: claim the next one of a kind (and open it),
// complete it once every edit is saved, or release it back to the queue. The held task is
// store.state.task; the heartbeat that keeps its lease is workspace/heartbeat.js.

import { errorText } from './api.js';

const KIND_NAMES = { objects: 'objects', points: 'points', review: 'review',
  double: 'double-annotation' };

/** Where a task is worked on: its video, or the review of its track. */
export function taskHash(task) {
  return task.kind === 'review' ? `#/videos/${task.video_id}/review/${task.track_id}`
    : `#/videos/${task.video_id}`;
}

export class Tasks {
  /** `go(hash)`: open a route (again when it is the current one). */
  constructor({ store, api, sync, go }) {
    Object.assign(this, { store, api, sync, go });
  }

  /** Claim (or resume) a task of `kind` and open it (204: say there is none). */
  async next(kind) {
    const { store } = this;
    try {
      const task = await this.api.nextTask(kind, store.state.project?.id);
      if (!task) {
        store.notify(`No ${KIND_NAMES[kind]} task for you now`);
        return;
      }
      store.setTask(task);
      this.go(taskHash({ ...task, kind }));
    } catch (err) {
      store.notify(errorText(err));
    }
  }

  async complete(task) {
    const { store } = this;
    try {
      await this.sync.flushAll();
      const saved = store.saveSummary();
      if (saved.state !== 'saved') {
        store.notify('Not completed: some edits are not saved yet; wait for "saved" and try again');
        return;
      }
      const done = await this.api.completeTask(task.id);
      store.setTask(null);
      store.notify(`Task ${done.id} done: ${KIND_NAMES[done.kind]} complete`);
    } catch (err) {
      store.notify(errorText(err));
    }
  }

  async release(task) {
    try {
      await this.api.releaseTask(task.id);
      this.store.setTask(null);
      this.store.notify(`Task ${task.id} is back in the queue`);
    } catch (err) {
      this.store.notify(errorText(err));
    }
  }
}
