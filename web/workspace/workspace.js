// The annotation page's controller: opens a video (its frames, tracks and objects, the
// review when one is asked for, the suggestions) and closes it, follows its flow progress,
// renders the views from the store, and wires the views' events to the parts that act on
// them: playback.js, editing.js, undo.js, review.js, hints.js, heartbeat.js, suggestions.js.

import { poll } from '../lib/poll.js';
import { settled } from '../lib/status.js';
import { Editing, boxInfo } from './editing.js';
import { Heartbeat } from './heartbeat.js';
import { Hints } from './hints.js';
import { Playback } from './playback.js';
import { Review } from './review.js';
import { listTracks, sceneOf } from './scene.js';
import { Undo } from './undo.js';

const FLOW_POLL_MS = 3000;

export class Workspace {
  /** `root`: the annotation page; `views`: chrome, frame, player, list, timeline, info. */
  constructor({ store, api, sync, views, suggestions, root }) {
    Object.assign(this, { store, api, sync, views, suggestions, root });
    this.flowPoll = null;
    const redraw = {
      canvas: () => this.renderCanvas(), lists: () => this.renderLists(),
      timeline: () => this.renderTimeline(), info: () => this.renderInfo(),
      player: () => this.renderPlayer(), cache: () => this.renderCache(),
    };
    this.heartbeat = new Heartbeat({ store, api });
    this.review = new Review({ store, api, sync, heartbeat: this.heartbeat });
    this.playback = new Playback({ store, api, redraw });
    this.editing = new Editing({ store, sync, review: this.review, redraw });
    this.undo = new Undo({ store, api, sync, review: this.review, redraw });
    this.bindViews();
    store.on('frame', () => this.playback.onFrame());
    for (const topic of ['docs', 'selection', 'mode', 'display', 'review', 'video-info']) {
      store.on(topic, () => this.renderAll());
    }
    store.on('playback', () => this.renderPlayer());
    this.hints = new Hints({ store, api, redraw }); // after renderAll: it redraws on top
  }

  // --- the page ---------------------------------------------------------------------------
  show(visible) { this.root.hidden = !visible; }

  /** Open video `vid` (and the review of track `reviewTrack`), then say it is ready. */
  async open({ vid, reviewTrack }) {
    const { store, views } = this;
    delete this.root.dataset.ready;
    await this.load(vid, reviewTrack);
    const { task } = store.state;
    if (task && task.video_id === vid && task.kind !== 'review') {
      this.heartbeat.start(task.id);
      const obj = store.docs('object').find((o) => o.id === task.object_id);
      if (obj) store.select('object', obj.key);
    }
    this.renderTask();
    this.root.dataset.ready = String(vid); // everything loaded: tests and users may start
    const { project, video } = store.state;
    views.chrome.renderCrumbs([['Projects', '#/projects'],
      [project.name, `#/projects/${project.id}`],
      [reviewTrack ? `${video.name} · review` : video.name, null]]);
    views.chrome.renderSave(store.saveSummary());
  }

  leave() { this.close(); }

  async load(videoId, reviewTrackId = null) {
    const { store, api } = this;
    this.close();
    const video = await api.video(videoId);
    const project = await api.project(video.project_id);
    store.openVideo(video, project);
    this.playback.load(video);
    const [tracks, objects] = await Promise.all([api.tracks(video.id), api.objects(video.id)]);
    store.setDocs('track', tracks);
    store.setDocs('object', objects);
    await this.undo.loadDeleted();
    this.suggestions.open(video.id);
    if (reviewTrackId) await this.review.open(reviewTrackId);
    this.playback.onFrame();
    this.followFlow();
  }

  close() {
    this.playback.close();
    this.suggestions.close();
    this.flowPoll?.cancel();
    this.heartbeat.stop();
  }

  /** Keep flow progress current while the assist is being prepared. */
  followFlow() {
    this.flowPoll?.cancel();
    const { video } = this.store.state;
    if (!video || settled(video.flow_status)) return;
    this.flowPoll = poll(async () => {
      const fresh = await this.api.video(video.id);
      if (this.store.state.video?.id !== video.id) return false;
      this.store.setVideoInfo(fresh);
      return !settled(fresh.flow_status);
    }, { every: FLOW_POLL_MS });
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

  renderCanvas() {
    const { state } = this.store;
    if (!state.video) return;
    this.views.frame.render(sceneOf(state, { image: this.playback.image,
      readOnly: this.review.readOnly, draftBox: this.editing.draftBox }));
  }

  renderLists() {
    const { state } = this.store;
    const { mode, selected, video, project } = state;
    const { readOnly } = this.review;
    this.views.list.render({ mode, objects: state.docs.object, selectedObject: selected.object,
      tracks: listTracks(state.docs), selectedTrack: selected.track, readOnly,
      boxInfo: (o) => boxInfo(o, video.n_frames, project.box_interval),
      deleted: this.undo.deleted });
    this.views.chrome.renderMode(mode, readOnly, this.store.selected('track'), state);
  }

  renderTimeline() {
    const { video, t, selected, review } = this.store.state;
    if (!video) return;
    const reviewed = review?.suspicious ? this.review.reviewedDoc() : null;
    this.views.timeline.render({ tracks: this.store.docs('track'), selected: selected.track, t,
      n: video.n_frames,
      suspicious: reviewed ? { key: reviewed.key, frames: review.suspicious } : null,
      hints: this.hints.current });
  }

  renderInfo() {
    const { video, t } = this.store.state;
    const track = this.store.selected('track');
    const { current: hints } = this.hints;
    this.views.info.render({ video, t, track, readOnly: this.review.readOnly,
      hints: hints?.key === track?.key ? hints : null });
  }

  renderPlayer() {
    const { video, t, playing, speed, step, display } = this.store.state;
    if (video) this.views.player.render({ t, n: video.n_frames, playing, speed, step, display });
  }

  renderCache() {
    const { video, t } = this.store.state;
    const { frames } = this.playback;
    if (frames && video) this.views.player.renderCache(frames.cachedRuns(), video.n_frames, t);
  }

  /** The task bar: the held task, while its video is open. */
  renderTask() {
    const s = this.store.state;
    this.views.chrome.renderTask(s.task, s.route.name === 'video' ? s.video : null,
      s.docs.object);
  }

  // --- wiring -----------------------------------------------------------------------------
  bindViews() {
    const { store, playback, editing, undo } = this;
    const { frame, player, list, timeline, info, chrome } = this.views;
    frame.bind('click', (p) => editing.click(p));
    frame.bind('dragkey', (d) => editing.dragKey(d));
    frame.bind('box', (b) => editing.box(b));
    frame.bind('pick', (p) => editing.pick(p));
    frame.bind('zoom', (z) => player.renderZoom(z));
    frame.bind('hover', (p) => chrome.renderHud(p, frame.zoom()));
    player.bind('seek', (t) => store.seek(t));
    player.bind('step', (d) => playback.step(d));
    player.bind('first', () => store.seek(0));
    player.bind('last', () => store.seek(Infinity));
    player.bind('play', () => playback.toggle());
    player.bind('speed', (v) => store.setSpeed(v));
    player.bind('stepSize', (v) => store.setStep(v));
    player.bind('display', (d) => store.setDisplay(d));
    player.bind('fit', () => frame.fit());
    list.bind('select', (key) => store.select(
      store.state.mode === 'objects' ? 'object' : 'track', key));
    list.bind('tag', ({ key, tag }) => editing.setTag(key, tag));
    list.bind('label', ({ key, label }) => store.edit('object', key, { type: 'label', label }));
    list.bind('restore', (what) => undo.restoreDeleted(what));
    timeline.bind('select', (key) => store.select('track', key));
    timeline.bind('seek', (t) => store.seek(t));
    timeline.bind('retime', (move) => editing.retime(move));
    info.bind('seek', (t) => store.seek(t));
    info.bind('delete', (t) => editing.deleteAt(t));
  }
}
