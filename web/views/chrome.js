// Everything around the canvas: top bar (crumbs, save state, user), stage tabs and action
// buttons, the review bar, the HUD and the toast. Events: logout, help, mode, new, exit,
// delete, linear, newObject, deleteBox, nextDue, submit, removeTrack, removeObject, undo,
// redo, and from the review bar agree,
// correct, send, cancel, nextReview, comment (text), seek (t), and from the task bar
// completeTask, releaseTask.

import { clear, h } from '../lib/dom.js';

export class ChromeView {
  constructor(doc) {
    const q = (s) => doc.querySelector(s);
    this.el = {
      crumbs: q('#crumbs'), save: q('#save-state'), user: q('#user'), logout: q('#logout'),
      tabObjects: q('#stage-objects'), tabPoints: q('#stage-points'),
      pointActions: q('#point-actions'), objectActions: q('#object-actions'),
      exit: q('#track-exit'), del: q('#track-delete'), submit: q('#track-submit'),
      newTrack: q('#track-new'), linear: q('#track-linear'), label: q('#object-label'),
      newObject: q('#object-new'), review: q('#review-bar'), hud: q('#hud'), toast: q('#toast'),
      task: q('#task-bar'), undo: q('#undo'), redo: q('#redo'), removeTrack: q('#track-remove'),
    };
    this.handlers = {};
    const on = (el, ev, name, detail) => el.addEventListener(ev, () => this.fire(name, detail?.()));
    on(this.el.logout, 'click', 'logout');
    on(q('#help-button'), 'click', 'help');
    on(this.el.tabObjects, 'click', 'mode', () => 'objects');
    on(this.el.tabPoints, 'click', 'mode', () => 'points');
    on(this.el.newTrack, 'click', 'new');
    on(this.el.exit, 'click', 'exit');
    on(this.el.del, 'click', 'delete');
    on(this.el.linear, 'change', 'linear');
    on(this.el.submit, 'click', 'submit');
    on(this.el.newObject, 'click', 'newObject', () => this.takeLabel());
    on(q('#object-delete-box'), 'click', 'deleteBox');
    on(q('#object-next-due'), 'click', 'nextDue');
    on(this.el.removeTrack, 'click', 'removeTrack');
    on(q('#object-remove'), 'click', 'removeObject');
    on(this.el.undo, 'click', 'undo');
    on(this.el.redo, 'click', 'redo');
    this.el.label.addEventListener('keydown', (e) => {
      e.stopPropagation();
      if (e.key === 'Enter') this.fire('newObject', this.takeLabel());
    });
    // Buttons must not keep focus: Space and arrows belong to the player afterwards.
    for (const b of doc.querySelectorAll('button')) b.addEventListener('mouseup', () => b.blur());
    this.toastTimer = null;
  }

  bind(event, handler) { this.handlers[event] = handler; }

  fire(event, detail) { this.handlers[event]?.(detail); }

  takeLabel() {
    const label = this.el.label.value.trim();
    this.el.label.value = '';
    return label;
  }

  renderSession(session) {
    this.el.user.textContent = session ? `${session.user.username} (${session.user.role})` : '';
    this.el.logout.hidden = !session;
    this.el.save.hidden = !session; // nothing to save before signing in
  }

  /** crumbs: [[text, href|null], ...] */
  renderCrumbs(crumbs) {
    clear(this.el.crumbs).append(...crumbs.map(([text, href]) => (href
      ? h('a', { href }, text) : h('span', {}, text))));
  }

  renderSave(summary) {
    const text = {
      saved: summary.conflicts ? `saved · ${summary.conflicts} conflict(s) resolved by merging`
        : 'saved',
      pending: 'changes pending…',
      saving: 'saving…',
      conflict: `conflict: ${summary.doc?.error ?? 'merging'}`,
      error: `not stored: ${summary.doc?.error ?? 'error'}`,
    }[summary.state];
    this.el.save.textContent = text;
    this.el.save.dataset.state = summary.state;
    this.el.save.title = summary.doc?.error ?? text;
  }

  renderHistory(history) {
    this.el.undo.disabled = !history.canUndo();
    this.el.redo.disabled = !history.canRedo();
  }

  renderMode(mode, readOnly, track, state) {
    this.el.tabObjects.setAttribute('aria-selected', String(mode === 'objects'));
    this.el.tabPoints.setAttribute('aria-selected', String(mode === 'points'));
    this.el.pointActions.hidden = mode !== 'points';
    this.el.objectActions.hidden = mode !== 'objects' || readOnly;
    for (const b of [this.el.newTrack, this.el.exit, this.el.del, this.el.linear]) {
      b.disabled = readOnly;
    }
    this.el.removeTrack.disabled = readOnly || Boolean(state.review) || !track;
    this.el.linear.checked = track?.interpolation === 'linear';
    const double = state.task?.kind === 'double' && state.task.video_id === state.video?.id;
    const submittable = !readOnly && !double && track?.id != null && track.state === 'draft';
    this.el.submit.disabled = !submittable;
    this.el.submit.title = double ? 'Double-annotation tracks are not reviewed: Complete task '
      + 'when every query point is tracked'
      : submittable ? 'Hand this track to review (another annotator)'
        : `Only a saved draft can be submitted${track?.state ? ` (this track is ${track.state})` : ''}`;
    const full = state.docs.object.length >= (state.project?.max_objects ?? Infinity);
    this.el.newObject.disabled = full;
    this.el.newObject.title = full ? `at most ${state.project.max_objects} objects` : 'NEW object (n)';
  }

  renderReview(review) {
    this.el.review.hidden = !review;
    if (!review) return;
    const prev = review.previous
      ? `round ${review.previous.round}'s result r${review.previous.revision} by `
        + `${review.previous.by} overlaid (white, dashed)`
      : 'first round: nothing earlier to compare';
    const button = (text, event, testid, attrs = {}) => h('button', { type: 'button',
      dataset: { testid }, onclick: () => this.fire(event), ...attrs }, text);
    const open = !review.outcome;
    const verdicts = !open ? [h('b', { dataset: { testid: 'review-outcome' } }, review.outcome)]
      : review.correcting
        ? [button('Send correction', 'send', 'review-send', { class: 'primary' }),
          button('Cancel', 'cancel', 'review-cancel')]
        : [button('Agree', 'agree', 'review-agree', { class: 'primary' }),
          button('Correct', 'correct', 'review-correct',
            { title: 'Edit the keyframes, then send the correction' })];
    const input = h('input', { placeholder: 'comment on this frame', maxlength: '2000',
      dataset: { testid: 'comment-text' } });
    input.addEventListener('keydown', (e) => {
      e.stopPropagation();
      if (e.key === 'Enter' && input.value.trim()) this.fire('comment', input.value.trim());
    });
    const comments = h('ul', { class: 'plain comments', dataset: { testid: 'comments' } },
      ...(review.comments ?? []).map((c) => h('li', { onclick: () => this.fire('seek', c.t) },
        h('b', {}, `frame ${c.t}`), ' ', c.text)));
    const round = review.task ? ` · round ${review.task.round}` : '';
    const marks = review.suspicious ?? [];
    const suspicious = h('span', { class: 'muted', dataset: { testid: 'suspicious',
      frames: marks.join(',') } }, marks.length
      ? `${marks.length} suspicious frame${marks.length > 1 ? 's' : ''} (orange on the timeline; `
        + 's / Shift+S to jump)' : 'no suspicious frames');
    clear(this.el.review).append(
      h('div', { class: 'row' },
        h('b', {}, `Review of track ${review.trackId} r${review.revision}${round}`),
        h('span', { class: 'muted' }, review.correcting ? 'correcting: edits are sent with the '
          + 'verdict' : prev), suspicious,
        h('span', { class: 'spacer' }), ...verdicts,
        button('Next review task', 'nextReview', 'review-next'),
        h('a', { href: `#/videos/${review.videoId}` }, 'Leave review')),
      h('div', { class: 'row' }, input, comments));
  }

  /** The held objects, points or double task of the open video, with Complete / Release. */
  renderTask(task, video, objects = []) {
    const shown = Boolean(task && video && task.video_id === video.id && task.kind !== 'review');
    this.el.task.hidden = !shown;
    if (!shown) return;
    const label = objects.find((o) => o.id === task.object_id)?.label;
    const what = {
      objects: 'choose the objects of this video, a box on every due frame, a label each',
      points: `track the points of object ${label === undefined ? task.object_id : `"${label}"`}`,
      double: 'track each query point on from its ENTER, independently: the first round is '
        + 'hidden from you until this task is done',
    }[task.kind] ?? task.kind;
    const lease = task.lease_expires_at
      ? `lease until ${new Date(task.lease_expires_at).toLocaleTimeString()}` : '';
    const button = (text, event, testid, attrs = {}) => h('button', { type: 'button',
      dataset: { testid }, onclick: () => this.fire(event, task), ...attrs }, text);
    clear(this.el.task).append(h('div', { class: 'row' },
      h('b', { dataset: { testid: 'task-title' } }, `Task ${task.id} · ${task.kind}`),
      h('span', {}, what), h('span', { class: 'muted' }, lease), h('span', { class: 'spacer' }),
      button('Complete task', 'completeTask', 'task-complete', { class: 'primary' }),
      button('Release', 'releaseTask', 'task-release',
        { title: 'Give the task back to the queue' })));
  }

  renderHud(p, zoom) {
    this.el.hud.textContent = p ? `x ${p.x.toFixed(2)}  y ${p.y.toFixed(2)}  ·  ${zoom.toFixed(1)}×`
      : `${zoom.toFixed(1)}×`;
  }

  toast(text) {
    clearTimeout(this.toastTimer);
    this.el.toast.textContent = text ?? '';
    this.el.toast.hidden = !text;
    if (text) this.toastTimer = setTimeout(() => { this.el.toast.hidden = true; }, 3500);
  }
}
