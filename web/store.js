// The single owner of client state. Views and services read `store.state` and call the
// methods below; every change emits a topic so subscribers redraw what they show.
//
// Tracks and objects are "docs": the local copy, the revision it is based on, and the ops
// not yet saved (`pending`). Saving and conflict handling live in sync.js; they report back
// through docSaving / docSaved / docRebased / docFailed. Every edit is also a step of the
// open video's undo history (`history`, lib/history.js).

import { History } from './lib/history.js';
import { KINDS, replay } from './lib/ops.js';
import { SESSION, load, loadPrefs, save, savePrefs } from './lib/persisted.js';

let nextKey = 1;

export class Store {
  constructor({ storage = null } = {}) {
    this.storage = storage;
    this.listeners = new Map();
    const prefs = loadPrefs(storage);
    this.state = {
      session: load(storage, SESSION),
      route: { name: 'login', params: {} },
      projects: [], project: null, videos: [], video: null,
      t: 0, direction: 1, playing: false, speed: prefs.speed, step: prefs.step,
      display: { brightness: 1, contrast: 1, magnifier: prefs.magnifier },
      mode: 'points', help: false, notice: null,
      docs: { track: [], object: [] },
      selected: { track: null, object: null },
      review: null, task: null,
      // TAP-Net suggestions of the open video (workspace/suggestions.js fetches them).
      suggestions: { videoId: null, items: [], status: '', accepting: null },
    };
    this.history = new History();
  }

  // --- events -----------------------------------------------------------------------------
  on(topic, fn) {
    const list = this.listeners.get(topic) ?? [];
    list.push(fn);
    this.listeners.set(topic, list);
    return () => list.splice(list.indexOf(fn), 1);
  }

  emit(topic, detail) {
    for (const fn of this.listeners.get(topic) ?? []) fn(this.state, detail);
  }

  persistPrefs() {
    const { speed, step, display } = this.state;
    savePrefs(this.storage, { speed, step, magnifier: display.magnifier });
  }

  // --- session and navigation -------------------------------------------------------------
  setSession(session) {
    this.state.session = session;
    save(this.storage, SESSION, session);
    this.emit('session');
  }

  setRoute(name, params = {}) {
    this.state.route = { name, params };
    this.emit('route');
  }

  setProjects(projects) { this.state.projects = projects; this.emit('projects'); }

  setProject(project, videos) {
    this.state.project = project;
    this.state.videos = videos;
    this.emit('projects');
  }

  setVideos(videos) { this.state.videos = videos; this.emit('projects'); }

  notify(text) { this.state.notice = text; this.emit('notice'); }

  // --- the open video ---------------------------------------------------------------------
  openVideo(video, project) {
    Object.assign(this.state, { video, project, t: 0, playing: false, review: null,
      mode: 'points' });
    this.state.docs = { track: [], object: [] };
    this.state.selected = { track: null, object: null };
    this.history.clear();
    this.emit('video');
    this.emit('history');
    this.emit('review');
  }

  setVideoInfo(video) { this.state.video = video; this.emit('video-info'); }

  seek(t) {
    const n = this.state.video?.n_frames ?? 1;
    const clamped = Math.max(0, Math.min(n - 1, Math.round(t)));
    if (clamped === this.state.t) return;
    this.state.direction = clamped >= this.state.t ? 1 : -1;
    this.state.t = clamped;
    this.emit('frame');
  }

  setPlaying(playing) { this.state.playing = playing; this.emit('playback'); }

  setSpeed(speed) { this.state.speed = speed; this.persistPrefs(); this.emit('playback'); }

  setStep(step) {
    this.state.step = Math.max(1, Math.min(1000, Math.round(step) || 10));
    this.persistPrefs();
    this.emit('playback');
  }

  setDisplay(changes) {
    Object.assign(this.state.display, changes);
    this.persistPrefs();
    this.emit('display');
  }

  setMode(mode) { this.state.mode = mode; this.emit('mode'); }

  setHelp(open) { this.state.help = open; this.emit('help'); }

  setReview(review) { this.state.review = review; this.emit('review'); }

  /** Change the suggestions' fields (videoId, items, status, accepting: an id or null). */
  setSuggestions(changes) {
    Object.assign(this.state.suggestions, changes);
    this.emit('suggestions');
  }

  /** The workflow task this session holds (a claimed review), or null. */
  setTask(task) { this.state.task = task; this.emit('task'); }

  // --- docs (tracks and objects) ----------------------------------------------------------
  docs(kind) { return this.state.docs[kind]; }

  doc(kind, key) { return this.state.docs[kind].find((d) => d.key === key) ?? null; }

  selected(kind) { return this.doc(kind, this.state.selected[kind]); }

  select(kind, key) {
    this.state.selected[kind] = key;
    this.emit('selection', kind);
  }

  setDocs(kind, serverDocs) {
    const n = this.state.video?.n_frames ?? 0;
    this.state.docs[kind] = serverDocs.map((s, i) => ({ ...this.fromServer(kind, s, n),
      colorIndex: i }));
    const keys = this.state.docs[kind].map((d) => d.key);
    if (!keys.includes(this.state.selected[kind])) this.state.selected[kind] = keys[0] ?? null;
    this.emit('docs', kind);
    this.emit('save');
  }

  /** A doc the server just made elsewhere (an accepted suggestion): appended, selected. */
  addServerDoc(kind, server) {
    const docs = this.state.docs[kind];
    const doc = { ...this.fromServer(kind, server, this.state.video?.n_frames ?? 0),
      colorIndex: docs.length };
    docs.push(doc);
    this.select(kind, doc.key);
    this.emit('docs', kind);
  }

  fromServer(kind, s, n) {
    const doc = { key: nextKey++, ...KINDS[kind].fromServer(s), server: s, pending: [],
      save: 'saved', error: null, conflicts: 0, seq: 0, drag: null };
    return kind === 'track' ? { ...doc, previewFrom: 'server' } : KINDS[kind].derive(doc, n);
  }

  /** A new local doc (saved when its first op arrives, or at once for objects). */
  addDoc(kind, fields) {
    const doc = { key: nextKey++, id: null, revision: 0, server: null, pending: [],
      save: 'saved', error: null, conflicts: 0, seq: 0, drag: null, ...fields };
    this.state.docs[kind].push(KINDS[kind].derive(doc, this.state.video?.n_frames ?? 0));
    this.state.selected[kind] = doc.key;
    this.emit('docs', kind);
    this.emit('selection', kind);
    return doc.key;
  }

  /** Apply an edit; false (and a notice) when it does not apply here. Unless `record` is
   * false (undo and redo themselves), it becomes a step of the undo history. */
  edit(kind, key, op, { quiet = false, record = true } = {}) {
    const doc = this.doc(kind, key);
    if (!doc) return false;
    const next = KINDS[kind].apply(doc, op);
    if (next === null) {
      if (!quiet) this.notify(describeRefusal(op));
      return false;
    }
    if (record) this.record({ type: 'edit', kind, key, op: op.type,
      before: KINDS[kind].fields(doc), after: KINDS[kind].fields(next) });
    this.replaceDoc(kind, key, { ...next, pending: [...doc.pending, op], save: 'pending',
      seq: doc.seq + 1, drag: null });
    this.emit('edit', { kind, key });
    return true;
  }

  record(step) { this.history.push(step); this.emit('history'); }

  /** Take a deleted doc out of the list; returns it, to put back with `reinsertDoc`. */
  removeDoc(kind, key) {
    const list = this.state.docs[kind];
    const i = list.findIndex((d) => d.key === key);
    if (i < 0) return null;
    const [doc] = list.splice(i, 1);
    if (this.state.selected[kind] === key) {
      this.state.selected[kind] = list[i]?.key ?? list[i - 1]?.key ?? null;
    }
    this.emit('docs', kind);
    this.emit('selection', kind);
    this.emit('save');
    return doc;
  }

  /** A restored doc back in its list, under its old key (the history names it by key). */
  reinsertDoc(kind, doc, server) {
    const fresh = { ...this.fromServer(kind, server, this.state.video?.n_frames ?? 0),
      key: doc.key, colorIndex: doc.colorIndex };
    const list = this.state.docs[kind];
    list.push(fresh);
    list.sort((a, b) => (a.id ?? Infinity) - (b.id ?? Infinity));
    this.emit('docs', kind);
    this.emit('save');
  }

  /** A keyframe being dragged: shown (and previewed) but not an op until it is dropped. */
  setDrag(key, drag) {
    const doc = this.doc('track', key);
    if (!doc) return;
    this.replaceDoc('track', key, { drag, seq: doc.seq + 1 });
    this.emit('drag', { key });
  }

  setPreview(key, seq, points, occluded) {
    const doc = this.doc('track', key);
    if (!doc || doc.seq !== seq) return;
    this.replaceDoc('track', key, { points, occluded, previewFrom: 'server' }, false);
    this.emit('docs', 'track');
  }

  replaceDoc(kind, key, changes, derive = true) {
    const list = this.state.docs[kind];
    const i = list.findIndex((d) => d.key === key);
    const merged = { ...list[i], ...changes };
    list[i] = derive && ('keyframes' in changes || 'drag' in changes)
      ? deriveWithDrag(kind, merged, this.state.video?.n_frames ?? 0) : merged;
    this.emit('docs', kind);
    this.emit('save');
  }

  docSaving(kind, key) { this.replaceDoc(kind, key, { save: 'saving' }, false); }

  /** The server stored the first `n` pending ops as `server`. */
  docSaved(kind, key, server, n) {
    const doc = this.doc(kind, key);
    if (!doc) return;
    const pending = doc.pending.slice(n);
    const base = KINDS[kind].fromServer(server);
    if (pending.length === 0) {
      const fresh = kind === 'track' ? { ...base, previewFrom: 'server' } : base;
      this.replaceDoc(kind, key, { ...fresh, server, pending, save: 'saved', error: null },
        kind !== 'track');
    } else {
      const { doc: local } = replay(KINDS[kind].apply, base, pending);
      this.replaceDoc(kind, key, { ...local, server, pending, save: 'pending', error: null });
    }
  }

  /** A 409: `server` is the newer revision; replay our pending ops on it. */
  docRebased(kind, key, server) {
    const doc = this.doc(kind, key);
    if (!doc) return;
    const base = KINDS[kind].fromServer(server);
    const { doc: local, skipped } = replay(KINDS[kind].apply, base, doc.pending);
    const pending = doc.pending.filter((op) => !skipped.includes(op));
    this.replaceDoc(kind, key, { ...local, server, pending,
      save: pending.length ? 'conflict' : 'saved',
      conflicts: doc.conflicts + 1, seq: doc.seq + 1,
      error: `revision ${server.revision} was saved by another session; ` +
        `your ${pending.length} edit(s) were re-applied on it` +
        (skipped.length ? ` (${skipped.length} no longer applied)` : '') });
    this.notify(`Conflict on ${kind} ${doc.id}: merged with revision ${server.revision}`);
  }

  docFailed(kind, key, message) {
    this.replaceDoc(kind, key, { save: 'error', error: message }, false);
  }

  /** One word for all docs: conflict > error > saving > pending > saved. */
  saveSummary() {
    const all = [...this.state.docs.track, ...this.state.docs.object];
    for (const s of ['conflict', 'error', 'saving', 'pending']) {
      const doc = all.find((d) => d.save === s);
      if (doc) return { state: s, doc };
    }
    return { state: 'saved', conflicts: all.reduce((n, d) => n + d.conflicts, 0) };
  }
}

function deriveWithDrag(kind, doc, n) {
  if (kind !== 'track') return KINDS[kind].derive(doc, n);
  const keyframes = doc.drag ? dragged(doc.keyframes, doc.drag) : doc.keyframes;
  return { ...KINDS.track.derive({ ...doc, keyframes }, n), keyframes: doc.keyframes };
}

function dragged(keyframes, { t, x, y }) {
  return keyframes.map((kf) => (kf.t === t ? { ...kf, x, y } : kf));
}

function describeRefusal(op) {
  if (op.type === 'exit') return `Frame ${op.t} is not in a visible stretch of this track`;
  if (op.type === 'delete') return `No keyframe on frame ${op.t}`;
  if (op.type === 'unbox') return `No box drawn on frame ${op.t}`;
  if (op.type === 'retime') return 'A keyframe moves only between its neighbouring keyframes';
  return `Cannot ${op.type} here`;
}
