// TAP-Net suggestions of the open video: ask the model for pre-labels (M points in each
// object's boxes), list the machine-made suggestions apart from the tracks, and accept one:
// the server makes it a draft track (sparse keyframes that reproduce the prediction), which
// joins the track list and is corrected like any other. Text only through text nodes.

import { clear, h } from '../lib/dom.js';

const POLL_MS = 1000;
const MAX_POLL_FAILURES = 10; // consecutive failed polls before giving up

export class SuggestionsPanel {
  /** `store`: the annotation store; `api`: the Api (its generic `request`). The panel puts
   * itself at the end of the left side panel (under the tracks) when a video first opens. */
  constructor({ store, api, anchor = () => document.querySelector('.side.left') }) {
    Object.assign(this, { store, api, anchor });
    this.root = null;
    this.videoId = null;
    this.items = [];
    this.status = '';
    this.timer = null;
    this.readOnly = false;
    this.accepting = null; // the suggestion whose accept request is in flight
  }

  /** In a review (read-only, or correcting the one reviewed track) nothing here may be
   * asked for or accepted. */
  setReadOnly(readOnly) {
    if (readOnly === this.readOnly) return;
    this.readOnly = readOnly;
    this.render();
  }

  mount() {
    if (this.root) return;
    const anchor = this.anchor();
    if (!anchor) return;
    this.root = h('section', { class: 'suggestions', dataset: { testid: 'suggestions' } });
    anchor.append(this.root);
  }

  async open(videoId) {
    clearTimeout(this.timer);
    this.mount();
    this.videoId = videoId;
    this.status = '';
    await this.refresh();
  }

  /** Stop polling (the workspace is leaving this video). */
  close() {
    clearTimeout(this.timer);
    this.videoId = null;
  }

  async refresh() {
    const videoId = this.videoId;
    const items = await this.api.request('GET', `/videos/${videoId}/suggestions?status=open`)
      .catch(() => []);
    if (videoId !== this.videoId) return;
    this.items = items;
    this.render();
  }

  async prelabel() {
    const videoId = this.videoId;
    try {
      const out = await this.api.request('POST', `/videos/${videoId}/prelabels`, {});
      this.status = `pre-labelling ${out.queries.length} points…`;
      this.render();
      this.poll(out.job.id, videoId);
    } catch (err) {
      this.status = err.detail ?? String(err);
      this.render();
    }
  }

  poll(jobId, videoId, failures = 0) {
    this.timer = setTimeout(async () => {
      const job = await this.api.request('GET', `/jobs/${jobId}`).catch(() => null);
      if (videoId !== this.videoId) return;
      if (!job && failures + 1 >= MAX_POLL_FAILURES) {
        this.status = `lost track of pre-label job ${jobId}; reopen the video to see its results`;
        this.render();
        return;
      }
      if (!job || job.status === 'queued' || job.status === 'running') {
        if (job) this.status = `pre-labelling… ${Math.round(job.progress * 100)}%`;
        this.render();
        this.poll(jobId, videoId, job ? 0 : failures + 1);
        return;
      }
      this.status = job.status === 'done' ? '' : `pre-labels failed: ${job.error}`;
      await this.refresh();
    }, POLL_MS);
  }

  async accept(suggestion) {
    // The server fits keyframes to the prediction along the flow: seconds, not instant.
    this.accepting = suggestion.id;
    this.status = `accepting suggestion ${suggestion.id}: fitting keyframes…`;
    this.render();
    try {
      const track = await this.api.request('POST', `/suggestions/${suggestion.id}/accept`, {});
      this.store.addServerDoc('track', track);
      this.status = `suggestion ${suggestion.id} is now track ${track.id}`;
      this.accepting = null;
      await this.refresh();
    } catch (err) {
      this.status = err.detail ?? String(err);
      this.accepting = null;
      this.render();
    }
  }

  render() {
    if (!this.root) return;
    clear(this.root);
    this.root.append(h('h3', {}, `Suggestions (${this.items.length})`),
      h('button', { type: 'button', dataset: { testid: 'prelabel' },
        title: 'TAP-Net pre-labels for M points inside each object\u2019s boxes',
        disabled: this.readOnly, onclick: () => this.prelabel() }, 'Pre-label with TAP-Net'));
    if (this.status) this.root.append(h('p', { class: 'legend' }, this.status));
    const list = h('ul', { class: 'plain' });
    for (const s of this.items) {
      const seen = s.occluded.filter((o) => !o).length;
      list.append(h('li', { dataset: { testid: 'suggestion' } },
        h('span', {}, `#${s.id} from t=${s.query.t}`),
        h('span', {}, ` visible on ${seen} of ${s.occluded.length} frames`),
        h('span', { class: 'legend', title: s.checkpoint_sha256 ?? '' }, ` ${s.model}`),
        h('button', { type: 'button', dataset: { testid: 'accept-suggestion' },
          disabled: this.readOnly || this.accepting !== null, onclick: () => this.accept(s) },
        this.accepting === s.id ? 'Accepting…' : 'Accept')));
    }
    this.root.append(list);
  }
}
