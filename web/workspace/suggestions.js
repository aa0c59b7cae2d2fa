// The controller of the open video's model suggestions: asks for pre-labels (M points in
// each object's boxes), follows the job, and accepts a suggestion: a server job makes it a
// draft track (the few keyframes that reproduce the prediction), followed to its end, and
// the track joins the track list and is corrected like any other. State in
// `store.state.suggestions`; the view is views/suggestions.js.

import { errorText } from '../api.js';
import { percent } from '../lib/format.js';
import { poll } from '../lib/poll.js';
import { jobRunning } from '../lib/status.js';

const POLL_MS = 1000;
const MAX_POLL_FAILURES = 10; // consecutive failed polls before giving up

export class Suggestions {
  constructor({ store, api, timers = globalThis }) {
    Object.assign(this, { store, api, timers });
    this.jobPoll = null;
    this.acceptPoll = null;
  }

  get state() { return this.store.state.suggestions; }

  async open(videoId) {
    this.jobPoll?.cancel();
    this.acceptPoll?.cancel();
    this.store.setSuggestions({ videoId, items: [], status: '', accepting: null });
    await this.refresh();
  }

  /** Stop following the jobs (the workspace is leaving this video). */
  close() {
    this.jobPoll?.cancel();
    this.acceptPoll?.cancel();
    this.store.setSuggestions({ videoId: null, accepting: null });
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
      this.store.setSuggestions({ status: errorText(err) });
    }
  }

  /** Show the pre-label job's progress; at its end, its outcome and the new suggestions. */
  follow(jobId, videoId) {
    this.jobPoll?.cancel();
    this.jobPoll = this.followJob(jobId, videoId, {
      progress: (job) => `pre-labelling… ${percent(job.progress)}`,
      end: async (job) => {
        this.store.setSuggestions({ status: job.status === 'done' ? ''
          : `pre-labels failed: ${job.error}` });
        await this.refresh();
      },
      lost: () => this.store.setSuggestions({ status: `lost track of pre-label job ${jobId}; `
        + 'reopen the video to see its results' }),
    });
  }

  async accept(suggestion) {
    // The server fits keyframes to the prediction in a job (202 + job): follow it.
    const { videoId } = this.state;
    this.store.setSuggestions({ accepting: suggestion.id,
      status: `accepting suggestion ${suggestion.id}: fitting keyframes…` });
    try {
      const out = await this.api.request('POST', `/suggestions/${suggestion.id}/accept`, {});
      this.followAccept(out.job.id, suggestion.id, videoId);
    } catch (err) {
      this.store.setSuggestions({ accepting: null, status: errorText(err) });
    }
  }

  /** Show the accept job's progress; at its end, the track (or why not) and the list. */
  followAccept(jobId, suggestionId, videoId) {
    this.acceptPoll?.cancel();
    this.acceptPoll = this.followJob(jobId, videoId, {
      progress: (job) => `accepting suggestion ${suggestionId}… ${percent(job.progress)}`,
      end: async (job, here) => {
        let status;
        try {
          if (job.status !== 'done') throw new Error(`accepting failed: ${job.error}`);
          const accepted = await this.api.request('GET', `/suggestions/${suggestionId}`);
          const track = await this.api.request('GET', `/tracks/${accepted.track_id}`);
          if (!here()) return;
          this.store.addServerDoc('track', track);
          status = `suggestion ${suggestionId} is now track ${track.id}`;
        } catch (err) {
          if (!here()) return;
          status = err.detail ?? err.message;
        }
        this.store.setSuggestions({ accepting: null, status });
        await this.refresh();
      },
      lost: () => this.store.setSuggestions({ accepting: null,
        status: `lost track of accept job ${jobId}; reopen the video to see whether it made `
          + 'the track' }),
    });
  }

  /** Poll job `jobId` of video `videoId`: its status line from `progress(job)` while it runs,
   * then `end(job, here)` once it has ended, or `lost()` when it can no longer be read; none
   * of them once the video is left (`here()` says whether it still is open). */
  followJob(jobId, videoId, { progress, end, lost }) {
    const here = () => videoId === this.state.videoId;
    let job = null;
    const jobPoll = poll(async () => {
      job = await this.api.request('GET', `/jobs/${jobId}`);
      if (!here()) return false;
      const running = jobRunning(job.status);
      if (running) this.store.setSuggestions({ status: progress(job) });
      return running;
    }, { every: POLL_MS, giveUpAfter: MAX_POLL_FAILURES, timers: this.timers });
    jobPoll.done.then(async (how) => {
      if (how === 'stopped' && here()) await end(job, here);
    }, () => { if (here()) lost(); });
    return jobPoll;
  }
}
