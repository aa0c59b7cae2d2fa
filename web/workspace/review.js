// Review of a track and the annotator's hand-over to it: submitting a track, opening a
// review (the overlay of the track as the last round left it, the comments, the suspicious
// frames), the verdicts (agree; correct, then send the correction), comments, and what may
// be edited while a review is open.

import { errorText } from '../api.js';
import { linearDense } from '../lib/keyframes.js';
import { mergeModelFrames, nextFrame, suspiciousFrames } from '../lib/suspicious.js';

/** In a review and not correcting: nothing may change. */
export const isReadOnly = (review) => Boolean(review) && !review.correcting;

/** The revision the last round started from (made by someone else; none in round one). */
export function previousRevision(rounds, revisions) {
  const round = rounds.length ? rounds[rounds.length - 1] : null;
  const previous = round?.start_revision
    ? revisions.find((r) => r.revision === round.start_revision) : null;
  return previous ? { round, previous } : null;
}

/** Who made `revision`: a member's name, a user id, or an import. */
export function authorOf(revision, members) {
  const author = members.find((m) => m.user_id === revision.author_id);
  return author?.username ?? (revision.author_id ? `user ${revision.author_id}` : 'an import');
}

/** What the review bar says after a verdict. */
export function verdictOutcome(verdict, nextRound) {
  const done = verdict === 'agree' ? 'Agreed' : 'Corrected';
  return nextRound ? `${done}: round ${nextRound} goes to another reviewer`
    : `${done}: track accepted`;
}

/** `comments` with `comment` in frame order (then by id). */
export const withComment = (comments, comment) => [...comments, comment]
  .sort((a, b) => a.t - b.t || a.id - b.id);

export class Review {
  constructor({ store, api, sync, heartbeat }) {
    Object.assign(this, { store, api, sync, heartbeat });
  }

  get readOnly() { return isReadOnly(this.store.state.review); }

  /** May this track be edited here? In review only the reviewed track, while correcting;
   * elsewhere every track but those in review. */
  editable(tr) {
    const review = this.store.state.review;
    if (review) return Boolean(review.correcting) && tr?.id === review.trackId;
    if (tr?.state !== 'in_review') return true;
    this.store.notify(`Track ${tr.id} is in review: only its reviewer changes it now`);
    return false;
  }

  async open(trackId) {
    const { store, api } = this;
    const doc = store.docs('track').find((d) => d.id === trackId);
    if (!doc) throw new Error(`track ${trackId} is not a track of this video`);
    store.select('track', doc.key);
    const { video } = store.state;
    // The overlay is the track as this round found it: the last round's result, made by
    // someone else (none in the first round), never the holder's own previous autosave.
    const [revisions, rounds, members] = await Promise.all([api.revisions(trackId),
      api.rounds(trackId), api.members(video.project_id).catch(() => [])]);
    const last = previousRevision(rounds, revisions);
    let compare = null;
    if (last) {
      const { round, previous } = last;
      const dense = await api.interpolate(video.id,
        { keyframes: previous.keyframes, interpolation: previous.interpolation })
        .catch(() => linearDense(previous.keyframes, video.n_frames));
      compare = { keyframes: previous.keyframes, points: dense.points, color: '#ffffff',
        revision: previous.revision, round: round.number - 1, by: authorOf(previous, members) };
    }
    const held = store.state.task;
    const task = held?.track_id === trackId ? held : null;
    const comments = await api.comments(trackId).catch(() => []);
    const suspicious = await this.modelSuspicious(doc.server ?? doc,
      suspiciousFrames(doc.points, compare?.points ?? null));
    store.setReview({ trackId, videoId: video.id, revision: doc.revision,
      previous: compare, task, comments, correcting: false, outcome: null, suspicious });
    if (task) this.heartbeat.start(task.id);
    const first = doc.keyframes[0];
    if (first) store.seek(first.t);
  }

  /** `frames` with the model's suspicious frames of the track merged in. The score endpoint
   * answers 404 for a track the model has not scored, and Chromium logs every 404 as a
   * console error, so it is asked only when the track says it has a score. */
  async modelSuspicious(track, frames) {
    if (track?.score === undefined || track.score === null) return frames;
    const score = await this.api.trackScore(track.id).catch(() => null);
    return mergeModelFrames(frames, score, this.store.state.video.n_frames);
  }

  /** Jump to the next (direction > 0) or previous suspicious frame of the review. */
  jumpSuspicious(direction) {
    const { store } = this;
    const frames = store.state.review?.suspicious;
    if (!frames) { store.notify('Suspicious frames are marked in the review view'); return; }
    const target = nextFrame(frames, store.state.t, direction);
    if (target === null) {
      store.notify(`No suspicious frame ${direction > 0 ? 'after' : 'before'} this one`);
    } else {
      store.seek(target);
    }
  }

  /** Hand the selected track to review, once it is saved. */
  async submit() {
    const { store } = this;
    const tr = store.selected('track');
    if (!tr || this.readOnly) return;
    await this.sync.flush('track', tr.key);
    const doc = store.doc('track', tr.key);
    if (doc.id === null || doc.pending.length) {
      store.notify('Wait until the track is saved, then submit it');
      return;
    }
    try {
      store.docSaved('track', doc.key, await this.api.submitTrack(doc.id), 0);
      store.notify(`Track ${doc.id} submitted: another annotator reviews it next`);
    } catch (err) {
      store.notify(errorText(err));
    }
  }

  reviewedDoc() {
    const review = this.store.state.review;
    return this.store.docs('track').find((d) => d.id === review?.trackId) ?? null;
  }

  async verdict(body) {
    const { store } = this;
    const review = store.state.review;
    const doc = this.reviewedDoc();
    try {
      const out = await this.api.review(review.trackId, { ...body,
        base_revision: review.revision });
      const reviewed = doc.server?.points ?? null;
      store.docSaved('track', doc.key, out.track, doc.pending.length);
      this.heartbeat.stop();
      // After a correction the marks show what it changed against the reviewed revision.
      const suspicious = body.verdict === 'correct'
        ? suspiciousFrames(out.track.points, reviewed) : review.suspicious;
      store.setReview({ ...review, revision: out.track.revision, correcting: false,
        outcome: verdictOutcome(body.verdict, out.next_round), suspicious });
      store.setTask(null);
    } catch (err) {
      store.notify(errorText(err));
    }
  }

  agree() { return this.verdict({ verdict: 'agree' }); }

  startCorrection() {
    const doc = this.reviewedDoc();
    if (!doc) return;
    this.store.select('track', doc.key);
    this.store.setReview({ ...this.store.state.review, correcting: true });
    this.store.notify('Correct the keyframes, then press Send correction');
  }

  sendCorrection() {
    const doc = this.reviewedDoc();
    return this.verdict({ verdict: 'correct', keyframes: doc.keyframes,
      interpolation: doc.interpolation });
  }

  cancelCorrection() {
    const doc = this.reviewedDoc();
    this.store.docSaved('track', doc.key, doc.server, doc.pending.length);
    this.store.setReview({ ...this.store.state.review, correcting: false });
  }

  async addComment(text) {
    const { store } = this;
    const review = store.state.review;
    try {
      const comment = await this.api.addComment(review.trackId, { t: store.state.t, text });
      store.setReview({ ...store.state.review, comments: withComment(review.comments, comment) });
    } catch (err) {
      store.notify(errorText(err));
    }
  }
}
