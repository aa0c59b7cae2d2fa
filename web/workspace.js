// The annotation screen's controller: opens a video, keeps the frame cache and playback
// going, turns view events and shortcuts into store edits, and renders the views.

import { boxAt, boxFrames, missingFrames } from './lib/boxes.js';
import { colorOf } from './lib/dom.js';
import { FrameCache } from './lib/frames.js';
import { keyframeTimes, linearDense } from './lib/keyframes.js';
import { poll } from './lib/poll.js';
import { cacheCapacity } from './lib/prefetch.js';
import { mergeModelFrames, nextFrame, suspiciousFrames } from './lib/suspicious.js';

const HEARTBEAT_MS = 60_000; // while a held task is open and the user is active
const FLOW_POLL_MS = 3000;
// What an undo or redo notice calls each kind of edit.
const EDIT_NAMES = { click: 'keyframe', exit: 'EXIT', delete: 'keyframe deletion', tag: 'tag',
  interpolation: 'interpolation', retime: 'keyframe move', box: 'box', unbox: 'box deletion',
  label: 'label' };

export class Workspace {
  constructor({ store, api, sync, views, suggestions }) {
    Object.assign(this, { store, api, sync, views, suggestions });
    this.frames = null;
    this.image = null;
    this.deleted = { track: [], object: [] }; // a lead's view of what can be restored
    this.hints = null; // where to click next on the selected track (assist/hints.py)
    this.hintsOf = null; // "id:revision" the hints are (being) fetched for
    this.hover = null;
    this.draftBox = null;
    this.playTimer = null;
    this.flowPoll = null;
    this.beat = null;
    this.lastInput = 0;
    this.bindViews();
    const s = store;
    s.on('frame', () => this.onFrame());
    for (const topic of ['docs', 'selection', 'mode', 'display', 'review', 'video-info']) {
      s.on(topic, () => this.renderAll());
    }
    s.on('playback', () => this.renderPlayer());
    // Hints follow the selected track as saved (a new revision, or another track selected).
    s.on('docs', (_, kind) => { if (kind === 'track') this.refreshHints(); });
    s.on('selection', (_, kind) => { if (kind === 'track') this.refreshHints(); });
  }

  /** Ask for the selected track's hints when its saved revision is not the one they are of. */
  refreshHints() {
    const tr = this.store.selected('track');
    const want = tr?.id != null && tr.save === 'saved' ? `${tr.id}:${tr.revision}` : null;
    if (want === this.hintsOf) return;
    this.hintsOf = want;
    this.hints = null;
    if (!want) { this.renderTimeline(); return; }
    this.api.hints(tr.id).then((hints) => {
      if (this.hintsOf !== want) return; // another revision or track meanwhile
      this.hints = { ...hints, key: tr.key };
      this.renderTimeline();
      this.renderInfo();
    }).catch(() => {}); // best effort, as previews are
  }

  /** Jump to where the hints point: the frame to check next, or the proposed EXIT. */
  jumpHint(which) {
    const hints = this.hints;
    if (!hints || hints.key !== this.store.state.selected.track) {
      this.store.notify(hints?.note ?? 'No hints yet: they come once the track is saved');
      return;
    }
    const target = which === 'next' ? hints.next_click
      : hints.exits.find((f) => f >= this.store.state.t) ?? hints.exits[0];
    if (target == null) {
      this.store.notify(which === 'next' ? 'The flow agrees with this track on every frame'
        : 'No EXIT is proposed on this track');
    } else {
      this.store.seek(target);
    }
  }

  // --- opening ----------------------------------------------------------------------------
  async open(videoId, reviewTrackId = null) {
    this.close();
    const video = await this.api.video(videoId);
    const project = await this.api.project(video.project_id);
    this.store.openVideo(video, project);
    this.frames = new FrameCache({
      load: (t, signal) => this.api.frame(video.id, t, { signal }),
      nFrames: video.n_frames, capacity: cacheCapacity(video.width, video.height),
    });
    this.frames.onLoaded((t) => {
      if (t === this.store.state.t) this.showFrame();
      this.renderCache();
    });
    const [tracks, objects] = await Promise.all([this.api.tracks(video.id),
      this.api.objects(video.id)]);
    this.store.setDocs('track', tracks);
    this.store.setDocs('object', objects);
    await this.loadDeleted();
    this.suggestions.open(video.id);
    if (reviewTrackId) await this.openReview(reviewTrackId);
    this.onFrame();
    this.pollVideo();
  }

  async openReview(trackId) {
    const doc = this.store.docs('track').find((d) => d.id === trackId);
    if (!doc) throw new Error(`track ${trackId} is not a track of this video`);
    this.store.select('track', doc.key);
    // The overlay is the track as this round found it: the last round's result, made by
    // someone else (none in the first round), never the holder's own previous autosave.
    const [revisions, rounds, members] = await Promise.all([this.api.revisions(trackId),
      this.api.rounds(trackId), this.api.members(this.store.state.video.project_id)
        .catch(() => [])]);
    const round = rounds.length ? rounds[rounds.length - 1] : null;
    const previous = round?.start_revision
      ? revisions.find((r) => r.revision === round.start_revision) : null;
    let compare = null;
    if (previous) {
      const dense = await this.api.interpolate(this.store.state.video.id,
        { keyframes: previous.keyframes, interpolation: previous.interpolation })
        .catch(() => linearDense(previous.keyframes, this.store.state.video.n_frames));
      const author = members.find((m) => m.user_id === previous.author_id);
      compare = { keyframes: previous.keyframes, points: dense.points, color: '#ffffff',
        revision: previous.revision, round: round.number - 1,
        by: author?.username ?? (previous.author_id ? `user ${previous.author_id}` : 'an import') };
    }
    const held = this.store.state.task;
    const task = held?.track_id === trackId ? held : null;
    const comments = await this.api.comments(trackId).catch(() => []);
    const suspicious = await this.modelSuspicious(doc.server ?? doc,
      suspiciousFrames(doc.points, compare?.points ?? null));
    this.store.setReview({ trackId, videoId: this.store.state.video.id, revision: doc.revision,
      previous: compare, task, comments, correcting: false, outcome: null, suspicious });
    if (task) this.startHeartbeat(task.id);
    const first = doc.keyframes[0];
    if (first) this.store.seek(first.t);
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
    const frames = this.store.state.review?.suspicious;
    if (!frames) { this.store.notify('Suspicious frames are marked in the review view'); return; }
    const target = nextFrame(frames, this.store.state.t, direction);
    if (target === null) {
      this.store.notify(`No suspicious frame ${direction > 0 ? 'after' : 'before'} this one`);
    } else {
      this.store.seek(target);
    }
  }

  close() {
    this.stopPlay();
    this.suggestions.close();
    this.flowPoll?.cancel();
    this.stopHeartbeat();
    this.frames?.close();
    this.frames = null;
    this.image = null;
  }

  /** Keep flow progress current while the assist is being prepared. */
  pollVideo() {
    this.flowPoll?.cancel();
    const final = (video) => !video || ['ready', 'failed'].includes(video.flow_status);
    if (final(this.store.state.video)) return;
    const { id } = this.store.state.video;
    this.flowPoll = poll(async () => {
      const fresh = await this.api.video(id);
      if (this.store.state.video?.id !== id) return false;
      this.store.setVideoInfo(fresh);
      return !final(fresh);
    }, { every: FLOW_POLL_MS });
  }

  get readOnly() {
    const review = this.store.state.review;
    return Boolean(review) && !review.correcting;
  }

  /** May this track be edited here? In review only the reviewed track, while correcting;
   * elsewhere every track but those in review. */
  editable(tr) {
    const review = this.store.state.review;
    if (review) return Boolean(review.correcting) && tr?.id === review.trackId;
    if (tr?.state !== 'in_review') return true;
    this.store.notify(`Track ${tr.id} is in review: only its reviewer changes it now`);
    return false;
  }

  // --- workflow: submit, review verdicts, comments, heartbeats ----------------------------
  async submit() {
    const tr = this.store.selected('track');
    if (!tr || this.readOnly) return;
    await this.sync.flush('track', tr.key);
    const doc = this.store.doc('track', tr.key);
    if (doc.id === null || doc.pending.length) {
      this.store.notify('Wait until the track is saved, then submit it');
      return;
    }
    try {
      this.store.docSaved('track', doc.key, await this.api.submitTrack(doc.id), 0);
      this.store.notify(`Track ${doc.id} submitted: another annotator reviews it next`);
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
    }
  }

  reviewedDoc() {
    const review = this.store.state.review;
    return this.store.docs('track').find((d) => d.id === review?.trackId) ?? null;
  }

  async verdict(body) {
    const review = this.store.state.review;
    const doc = this.reviewedDoc();
    try {
      const out = await this.api.review(review.trackId, { ...body,
        base_revision: review.revision });
      const reviewed = doc.server?.points ?? null;
      this.store.docSaved('track', doc.key, out.track, doc.pending.length);
      this.stopHeartbeat();
      const done = body.verdict === 'agree' ? 'Agreed' : 'Corrected';
      const outcome = out.next_round
        ? `${done}: round ${out.next_round} goes to another reviewer`
        : `${done}: track accepted`;
      // After a correction the marks show what it changed against the reviewed revision.
      const suspicious = body.verdict === 'correct'
        ? suspiciousFrames(out.track.points, reviewed) : review.suspicious;
      this.store.setReview({ ...review, revision: out.track.revision, correcting: false,
        outcome, suspicious });
      this.store.setTask(null);
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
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
    const review = this.store.state.review;
    try {
      const comment = await this.api.addComment(review.trackId, { t: this.store.state.t, text });
      const comments = [...review.comments, comment].sort((a, b) => a.t - b.t || a.id - b.id);
      this.store.setReview({ ...this.store.state.review, comments });
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
    }
  }

  /** Keep the lease of a held task while the user works (and count that time). */
  startHeartbeat(taskId) {
    this.stopHeartbeat();
    this.lastInput = Date.now();
    this.beat = poll(async () => {
      if (Date.now() - this.lastInput >= HEARTBEAT_MS) return true; // away: no beat
      try {
        this.store.setTask(await this.api.heartbeat(taskId));
      } catch (err) {
        if (err.status !== 403 && err.status !== 409) return true; // offline: the next retries
        this.store.setTask(null);
        this.store.notify(`Task ${taskId} is no longer yours: ${err.detail}`);
        return false;
      }
      return true;
    }, { every: HEARTBEAT_MS });
  }

  stopHeartbeat() { this.beat?.cancel(); }

  noteInput() { this.lastInput = Date.now(); }

  // --- frames and playback ----------------------------------------------------------------
  onFrame() {
    if (!this.frames) return;
    const { t, direction } = this.store.state;
    this.frames.setFocus(t, direction);
    this.showFrame();
    this.renderPlayer();
    this.renderTimeline();
    this.renderInfo();
    this.renderCache();
  }

  showFrame() {
    const img = this.frames?.get(this.store.state.t);
    if (img) this.image = img; // otherwise keep the last frame until this one arrives
    this.renderCanvas();
  }

  step(delta) { this.store.seek(this.store.state.t + delta); }

  togglePlay() {
    if (this.store.state.playing) this.stopPlay();
    else this.startPlay();
  }

  startPlay() {
    const { video } = this.store.state;
    if (!video) return;
    if (this.store.state.t >= video.n_frames - 1) this.store.seek(0);
    this.store.setPlaying(true);
    let last = performance.now();
    const tick = (now) => {
      if (!this.store.state.playing) return;
      const interval = 1000 / ((video.fps || 25) * this.store.state.speed);
      const next = this.store.state.t + 1;
      if (now - last >= interval && this.frames.has(next)) {
        last = now;
        this.store.seek(next);
        if (next >= video.n_frames - 1) { this.stopPlay(); return; }
      }
      this.playTimer = requestAnimationFrame(tick);
    };
    this.playTimer = requestAnimationFrame(tick);
  }

  stopPlay() {
    cancelAnimationFrame(this.playTimer);
    if (this.store.state.playing) this.store.setPlaying(false);
  }

  jumpKeyframe(direction) {
    const tr = this.store.selected('track');
    if (!tr) return;
    const { t } = this.store.state;
    const times = keyframeTimes(tr.keyframes);
    const target = direction > 0 ? times.find((f) => f > t) : [...times].reverse().find((f) => f < t);
    if (target !== undefined) this.store.seek(target);
  }

  // --- stage 2: points --------------------------------------------------------------------
  newTrack() {
    if (this.readOnly || this.store.state.review) return;
    const obj = this.store.selected('object');
    const n = this.store.docs('track').length;
    this.store.addDoc('track', { tag: obj ? `${obj.label} ${n + 1}` : '', interpolation: 'assist',
      keyframes: [], state: 'draft', objectId: obj?.id ?? null, colorIndex: n });
    this.store.notify('NEW track: click the point where it first appears');
    this.store.setMode('points');
  }

  trackForEdit() {
    if (this.readOnly) return null;
    const tr = this.store.selected('track');
    if (!tr) this.store.notify('Press NEW to start a track first');
    return tr && this.editable(tr) ? tr : null;
  }

  click({ x, y }) {
    const tr = this.store.selected('track') ?? (this.readOnly ? null : this.newTrackNow());
    if (!tr || this.readOnly || !this.editable(tr)) return;
    this.store.edit('track', tr.key, { type: 'click', t: this.store.state.t, x, y });
  }

  newTrackNow() {
    this.newTrack();
    return this.store.selected('track');
  }

  exit() {
    const tr = this.trackForEdit();
    if (!tr) return;
    const { t } = this.store.state;
    const p = tr.points[t];
    this.store.edit('track', tr.key, { type: 'exit', t, x: p?.[0] ?? 0, y: p?.[1] ?? 0 });
  }

  deleteHere() {
    if (this.store.state.mode === 'objects') { this.deleteBox(); return; }
    const tr = this.trackForEdit();
    if (tr) this.store.edit('track', tr.key, { type: 'delete', t: this.store.state.t });
  }

  deleteAt(t) {
    const tr = this.trackForEdit();
    if (tr) this.store.edit('track', tr.key, { type: 'delete', t });
  }

  dragKey({ t, x, y, done }) {
    const tr = this.trackForEdit();
    if (!tr) return;
    if (done) this.store.edit('track', tr.key, { type: 'click', t, x, y });
    else this.store.setDrag(tr.key, { t, x, y });
  }

  /** A keyframe dragged along the timeline from frame `from` to `to`. */
  retime({ key, from, to }) {
    const tr = this.store.doc('track', key);
    if (!tr || this.readOnly || !this.editable(tr)) return;
    this.store.select('track', key);
    if (this.store.edit('track', key, { type: 'retime', from, to })) this.store.seek(to);
  }

  toggleLinear() {
    const tr = this.trackForEdit();
    if (!tr) return;
    const interpolation = tr.interpolation === 'linear' ? 'assist' : 'linear';
    this.store.edit('track', tr.key, { type: 'interpolation', interpolation });
  }

  setTag(key, tag) {
    if (!this.readOnly && this.editable(this.store.doc('track', key))) {
      this.store.edit('track', key, { type: 'tag', tag });
    }
  }

  selectRelative(delta) {
    const kind = this.store.state.mode === 'objects' ? 'object' : 'track';
    const docs = this.store.docs(kind);
    if (!docs.length) return;
    const i = docs.findIndex((d) => d.key === this.store.state.selected[kind]);
    this.store.select(kind, docs[(i + delta + docs.length) % docs.length].key);
  }

  // --- deleting, undo and redo -------------------------------------------------------------
  /** Delete the selected track (asking again once it has been reviewed); undo restores it. */
  async deleteTrack() {
    // Not trackForEdit: a lead may delete a track in review (the server says who may).
    const tr = this.store.selected('track');
    if (!tr) { this.store.notify('Select a track to delete'); return; }
    if (this.readOnly || this.store.state.review) return;
    if (tr.state !== 'draft' && !window.confirm(`Track ${tr.id} is ${tr.state.replace('_', ' ')}`
      + ': it has been reviewed. Delete it anyway? (a lead can restore it)')) return;
    await this.sync.flush('track', tr.key);
    const doc = this.store.doc('track', tr.key);
    if (doc.id === null) { this.store.removeDoc('track', doc.key); return; } // never stored
    try {
      await this.api.deleteTrack(doc.id);
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
      return;
    }
    this.store.removeDoc('track', doc.key);
    this.store.record({ type: 'delete', kind: 'track', key: doc.key, id: doc.id, doc });
    this.store.notify(`Track ${doc.id} deleted (Ctrl+Z brings it back)`);
    await this.loadDeleted();
  }

  /** Delete the selected object and its tracks (asking again when it has tracks). */
  async deleteObject() {
    const obj = this.store.selected('object');
    if (!obj || this.readOnly) { this.store.notify('Select an object to delete'); return; }
    const tracks = this.store.docs('track').filter((t) => obj.id !== null && t.objectId === obj.id);
    const reviewed = tracks.filter((t) => t.state !== 'draft').length;
    if (tracks.length && !window.confirm(`Delete ${obj.label} and its ${tracks.length} track(s)`
      + `${reviewed ? `, ${reviewed} of them reviewed` : ''}?`)) return;
    for (const t of tracks) await this.sync.flush('track', t.key);
    await this.sync.flush('object', obj.key);
    try {
      await this.api.deleteObject(obj.id);
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
      return;
    }
    const gone = this.removeObject(obj.key);
    this.store.record({ type: 'delete', kind: 'object', key: obj.key, id: obj.id, ...gone });
    this.store.notify(`${obj.label} deleted (Ctrl+Z brings it back)`);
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
    this.renderLists();
  }

  async restoreDeleted({ kind, id }) {
    try {
      if (kind === 'track') this.store.addServerDoc('track', await this.api.restoreTrack(id));
      else {
        this.store.addServerDoc('object', await this.api.restoreObject(id));
        const here = new Set(this.store.docs('track').map((d) => d.id));
        for (const t of await this.api.tracks(this.store.state.video.id)) {
          if (!here.has(t.id)) this.store.addServerDoc('track', t); // back with the object
        }
      }
      this.store.notify(`${kind} ${id} is back`);
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
    }
    await this.loadDeleted();
  }

  undo() { return this.travel(this.store.history.undo(), 'before'); }

  redo() { return this.travel(this.store.history.redo(), 'after'); }

  /** Take the `side` ('before' to undo, 'after' to redo) of a history step: an edit becomes a
   * new saved edit; a deletion is restored or made again through the API. */
  async travel(step, side) {
    const verb = side === 'before' ? 'Undone' : 'Redone';
    if (!step) { this.store.notify(`Nothing to ${verb === 'Undone' ? 'undo' : 'redo'}`); return; }
    const back = () => (side === 'before' ? this.store.history.redo() : this.store.history.undo());
    let done = false;
    try {
      done = step.type === 'edit' ? this.travelEdit(step, side)
        : await this.travelDelete(step, side === 'before');
    } catch (err) {
      this.store.notify(err.detail ?? String(err));
    }
    if (!done) back();
    else if (step.type === 'edit') this.store.notify(`${verb}: ${EDIT_NAMES[step.op] ?? step.op}`);
    else await this.loadDeleted();
    this.store.emit('history');
  }

  travelEdit(step, side) {
    const doc = this.store.doc(step.kind, step.key);
    if (!doc) { this.store.notify(`That ${step.kind} is not here any more`); return false; }
    if (this.readOnly || (step.kind === 'track' && !this.editable(doc))) return false;
    this.store.select(step.kind, step.key);
    return this.store.edit(step.kind, step.key, { type: 'set', fields: step[side] },
      { record: false });
  }

  async travelDelete(step, restore) {
    const { kind, id } = step;
    if (!restore) {
      await (kind === 'track' ? this.api.deleteTrack(id) : this.api.deleteObject(id));
      if (kind === 'track') this.store.removeDoc('track', step.key);
      else Object.assign(step, this.removeObject(step.key));
      this.store.notify(`Redone: ${kind} ${id} deleted`);
      return true;
    }
    if (kind === 'track') {
      this.store.reinsertDoc('track', step.doc, await this.api.restoreTrack(id));
    } else {
      this.store.reinsertDoc('object', step.doc, await this.api.restoreObject(id));
      for (const t of step.tracks) this.store.reinsertDoc('track', t, await this.api.track(t.id));
    }
    this.store.select(kind, step.key);
    this.store.notify(`Undone: ${kind} ${id} is back`);
    return true;
  }

  // --- stage 1: objects -------------------------------------------------------------------
  async newObject(label) {
    const { project } = this.store.state;
    const count = this.store.docs('object').length;
    if (count >= project.max_objects) {
      this.store.notify(`This project allows at most ${project.max_objects} objects per video`);
      return;
    }
    const key = this.store.addDoc('object', { label: label || `object ${count + 1}`, boxes: {},
      colorIndex: count });
    this.store.setMode('objects');
    await this.sync.flush('object', key);
    this.store.notify('Drag on the frame to draw its box');
  }

  box({ box, done }) {
    const obj = this.store.selected('object');
    if (!obj) { this.store.notify('Create an object first (NEW object)'); return; }
    if (!done) { this.draftBox = { box: { box, drawn: true }, label: obj.label }; this.renderCanvas(); return; }
    this.draftBox = null;
    this.store.edit('object', obj.key, { type: 'box', t: this.store.state.t, box });
  }

  pick({ x, y }) {
    const { t } = this.store.state;
    const hit = this.store.docs('object').find((o) => {
      const b = boxAt(o.boxes, t)?.box;
      return b && x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3];
    });
    if (hit) this.store.select('object', hit.key);
  }

  deleteBox() {
    const obj = this.store.selected('object');
    if (obj) this.store.edit('object', obj.key, { type: 'unbox', t: this.store.state.t });
  }

  nextDueBox() {
    const obj = this.store.selected('object');
    const { video, project, t } = this.store.state;
    if (!obj) return;
    const missing = missingFrames(obj.boxes, video.n_frames, project.box_interval);
    const target = missing.find((f) => f > t) ?? missing[0];
    if (target === undefined) this.store.notify('Every due frame of this object has a box');
    else this.store.seek(target);
  }

  boxInfo(o) {
    const { video, project } = this.store.state;
    return { drawn: boxFrames(o.boxes).length,
      due: missingFrames(o.boxes, video.n_frames, project.box_interval).length };
  }

  // --- rendering --------------------------------------------------------------------------
  renderAll() {
    if (!this.store.state.video) return;
    this.renderCanvas();
    this.renderLists();
    this.renderTimeline();
    this.renderInfo();
    this.renderPlayer();
  }

  scene() {
    const { video, t, mode, display, selected, review } = this.store.state;
    const objects = this.store.docs('object');
    const labels = new Map(objects.map((o) => [o.id, o.label]));
    return {
      image: this.image, width: video.width, height: video.height, t, mode, display,
      readOnly: this.readOnly, draftBox: this.draftBox,
      tracks: this.store.docs('track').map((tr) => ({ ...tr, color: colorOf(tr.colorIndex ?? 0),
        selected: tr.key === selected.track, label: tr.tag || labels.get(tr.objectId) || '' })),
      objects: objects.map((o) => ({ ...o, color: colorOf(o.colorIndex ?? 0),
        selected: o.key === selected.object, box: boxAt(o.boxes, t) })),
      compare: review?.previous ?? null,
    };
  }

  renderCanvas() {
    if (this.store.state.video) this.views.frame.render(this.scene());
  }

  renderLists() {
    const { mode, selected } = this.store.state;
    const objects = this.store.docs('object');
    const labels = new Map(objects.map((o) => [o.id, o.label]));
    this.views.list.render({ mode, objects, selectedObject: selected.object,
      tracks: this.store.docs('track').map((tr) => ({ ...tr, objectLabel: labels.get(tr.objectId) })),
      selectedTrack: selected.track, readOnly: this.readOnly, boxInfo: (o) => this.boxInfo(o),
      deleted: this.deleted });
    this.views.chrome.renderMode(mode, this.readOnly, this.store.selected('track'), this.store.state);
  }

  renderTimeline() {
    const { video, t, selected, review } = this.store.state;
    if (video) {
      const reviewed = review?.suspicious ? this.reviewedDoc() : null;
      this.views.timeline.render({ tracks: this.store.docs('track'), selected: selected.track, t,
        n: video.n_frames,
        suspicious: reviewed ? { key: reviewed.key, frames: review.suspicious } : null,
        hints: this.hints });
    }
  }

  renderInfo() {
    const { video, t } = this.store.state;
    const track = this.store.selected('track');
    this.views.info.render({ video, t, track, readOnly: this.readOnly,
      hints: this.hints?.key === track?.key ? this.hints : null });
  }

  renderPlayer() {
    const { video, t, playing, speed, step, display } = this.store.state;
    if (video) this.views.player.render({ t, n: video.n_frames, playing, speed, step, display });
  }

  renderCache() {
    const { video, t } = this.store.state;
    if (this.frames && video) this.views.player.renderCache(this.frames.cachedRuns(), video.n_frames, t);
  }

  // --- wiring -----------------------------------------------------------------------------
  bindViews() {
    const { frame, player, list, timeline, info } = this.views;
    frame.bind('click', (p) => this.click(p));
    frame.bind('dragkey', (d) => this.dragKey(d));
    frame.bind('box', (b) => this.box(b));
    frame.bind('pick', (p) => this.pick(p));
    frame.bind('zoom', (z) => player.renderZoom(z));
    frame.bind('hover', (p) => {
      this.hover = p;
      this.views.chrome.renderHud(p, frame.zoom());
    });
    player.bind('seek', (t) => this.store.seek(t));
    player.bind('step', (d) => this.step(d));
    player.bind('first', () => this.store.seek(0));
    player.bind('last', () => this.store.seek(Infinity));
    player.bind('play', () => this.togglePlay());
    player.bind('speed', (v) => this.store.setSpeed(v));
    player.bind('stepSize', (v) => this.store.setStep(v));
    player.bind('display', (d) => this.store.setDisplay(d));
    player.bind('fit', () => frame.fit());
    list.bind('select', (key) => this.store.select(
      this.store.state.mode === 'objects' ? 'object' : 'track', key));
    list.bind('tag', ({ key, tag }) => this.setTag(key, tag));
    list.bind('label', ({ key, label }) => this.store.edit('object', key, { type: 'label', label }));
    list.bind('restore', (what) => this.restoreDeleted(what));
    timeline.bind('select', (key) => this.store.select('track', key));
    timeline.bind('seek', (t) => this.store.seek(t));
    timeline.bind('retime', (move) => this.retime(move));
    info.bind('seek', (t) => this.store.seek(t));
    info.bind('delete', (t) => this.deleteAt(t));
  }
}
