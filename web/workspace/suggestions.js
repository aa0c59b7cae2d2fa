// The controller of the open video's TAP-Net suggestions: asks the model for pre-labels
// (M points in each object's boxes), follows the job, and accepts a suggestion: the server
// makes it a draft track (sparse keyframes that reproduce the prediction), which joins the
// track list and is corrected like any other. State in `store.state.suggestions`; the view
// is views/suggestions.js.

import { poll } from '../lib/poll.js';

const POLL_MS = 1000;
const MAX_POLL_FAILURES = 10; // consecutive failed polls before giving up

export class Suggestions {
  constructor({ store, api, timers = globalThis }) {
    Object.assign(this, { store, api, timers });
    this.jobPoll = null;
  }

  get state() { return this.store.state.suggestions; }

  async open(videoId) {
    this.jobPoll?.cancel();
    this.store.setSuggestions({ videoId, items: [], status: '' });
    await this.refresh();
  }

  /** Stop following a job (the workspace is leaving this video). */
  close() {
    this.jobPoll?.cancel();
    this.store.setSuggestions({ videoId: null });
  }

  async refresh() {
    const { videoId } = this.state;
    const items = await this.api.request('GET', `/videos/${videoId}/suggestions?status=open`)
      .catch(() => []);
    if (videoId === this.state.videoId) this.store.setSuggestions({ items });
  }

  async prelabel() {
    const { videoId } = this.state;
    try {
      const out = await this.api.request('POST', `/videos/${videoId}/prelabels`, {});
      this.store.setSuggestions({ status: `pre-labelling ${out.queries.length} points…` });
      this.follow(out.job.id, videoId);
    } catch (err) {
      this.store.setSuggestions({ status: err.detail ?? String(err) });
    }
  }

  /** Show the pre-label job's progress; at its end, its outcome and the new suggestions. */
  follow(jobId, videoId) {
    this.jobPoll?.cancel();
    const here = () => videoId === this.state.videoId;
    let job = null;
    this.jobPoll = poll(async () => {
      job = await this.api.request('GET', `/jobs/${jobId}`);
      if (!here()) return false;
      const running = job.status === 'queued' || job.status === 'running';
      if (running) {
        this.store.setSuggestions({ status: `pre-labelling… ${Math.round(job.progress * 100)}%` });
      }
      return running;
    }, { every: POLL_MS, giveUpAfter: MAX_POLL_FAILURES, timers: this.timers });
    this.jobPoll.done.then(async (end) => {
      if (end !== 'stopped' || !here()) return;
      this.store.setSuggestions({ status: job.status === 'done' ? ''
        : `pre-labels failed: ${job.error}` });
      await this.refresh();
    }, () => {
      if (!here()) return;
      this.store.setSuggestions({ status: `lost track of pre-label job ${jobId}; reopen the `
        + 'video to see its results' });
    });
  }

  async accept(suggestion) {
    // The server fits keyframes to the prediction along the flow: seconds, not instant.
    this.store.setSuggestions({ accepting: suggestion.id,
      status: `accepting suggestion ${suggestion.id}: fitting keyframes…` });
    try {
      const track = await this.api.request('POST', `/suggestions/${suggestion.id}/accept`, {});
      this.store.addServerDoc('track', track);
      this.store.setSuggestions({ accepting: null,
        status: `suggestion ${suggestion.id} is now track ${track.id}` });
      await this.refresh();
    } catch (err) {
      this.store.setSuggestions({ accepting: null, status: err.detail ?? String(err) });
    }
  }
}
