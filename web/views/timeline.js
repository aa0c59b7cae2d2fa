// One strip per track: visible spans, occluded spans, keyframes, the current frame, and on
// the reviewed track its suspicious frames (orange marks below), and on the selected track
// where to click next (yellow, above) and proposed EXITs (red, below). A keyframe can be dragged
// along its strip; a render asked for meanwhile (the flow's progress, hints arriving) waits for
// the release, since redrawing the strips would drop the drag. Events: select key, seek t,
// retime {key, from, to}.

import { clear, colorOf, h } from '../lib/dom.js';

export class TimelineView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.dragging = false;
    this.deferred = null; // the last render asked for while a keyframe was being dragged
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render(state) {
    if (this.dragging) { this.deferred = state; return; }
    this.deferred = null;
    const { tracks, selected, t, n, suspicious = null, hints = null } = state;
    clear(this.root);
    for (const tr of tracks) {
      const marks = suspicious?.key === tr.key ? suspicious.frames : null;
      const hinted = hints?.key === tr.key ? hints : null;
      const canvas = h('canvas', { dataset: { testid: 'timeline-strip',
        ...(marks ? { suspicious: marks.join(',') } : {}),
        ...(hinted?.next_click != null ? { nextClick: String(hinted.next_click) } : {}),
        ...(hinted?.exits.length ? { exits: hinted.exits.join(',') } : {}) } });
      const row = h('div', { class: `timeline-row${tr.key === selected ? ' selected' : ''}` },
        h('span', { class: 'name' }, tr.tag || (tr.id ? `track ${tr.id}` : 'new track')), canvas);
      canvas.addEventListener('pointerdown', (e) => {
        const r = canvas.getBoundingClientRect();
        const frameAt = (clientX) => Math.max(0, Math.min(n - 1,
          Math.floor(((clientX - r.left) / r.width) * n)));
        const from = keyframeNear(tr.keyframes, e.clientX - r.left, r.width, n);
        if (from === null) {
          this.handlers.select?.(tr.key);
          this.handlers.seek?.(frameAt(e.clientX));
          return;
        }
        // On a keyframe: a drag moves it; a click without moving seeks to it. Selecting
        // redraws the strips, so it waits for the release.
        canvas.setPointerCapture(e.pointerId);
        this.dragging = true;
        let to = from;
        const move = (ev) => {
          to = frameAt(ev.clientX);
          const moved = tr.keyframes.map((kf) => (kf.t === from ? { ...kf, t: to } : kf));
          strip(canvas, { ...tr, keyframes: moved }, t, n, marks, hinted);
        };
        const end = (released) => {
          canvas.removeEventListener('pointermove', move);
          canvas.removeEventListener('pointerup', up);
          canvas.removeEventListener('pointercancel', cancel);
          this.dragging = false;
          if (released) {
            this.handlers.select?.(tr.key);
            if (to === from) this.handlers.seek?.(from);
            else this.handlers.retime?.({ key: tr.key, from, to });
          }
          if (this.deferred) this.render(this.deferred);
        };
        const up = () => end(true);
        const cancel = () => end(false);
        canvas.addEventListener('pointermove', move);
        canvas.addEventListener('pointerup', up);
        canvas.addEventListener('pointercancel', cancel);
      });
      this.root.append(row);
      requestAnimationFrame(() => strip(canvas, tr, t, n, marks, hinted));
    }
  }
}

const GRAB_PX = 5; // how near (in CSS pixels) a press must be to a keyframe to drag it

/** The frame of the keyframe drawn nearest to `px` on a strip `width` wide, or null. */
function keyframeNear(keyframes, px, width, n) {
  let best = null;
  for (const kf of keyframes) {
    const d = Math.abs((kf.t / Math.max(1, n)) * width - px);
    if (d <= GRAB_PX && (best === null || d < best.d)) best = { t: kf.t, d };
  }
  return best?.t ?? null;
}

function strip(canvas, tr, t, n, marks, hinted) {
  const w = canvas.clientWidth;
  const hgt = canvas.clientHeight;
  if (!w) return;
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(hgt * dpr);
  const ctx = canvas.getContext('2d');
  ctx.scale(dpr, dpr);
  const x = (f) => (f / Math.max(1, n)) * w;
  const color = colorOf(tr.colorIndex);
  ctx.fillStyle = '#2a2e33';
  ctx.fillRect(0, 5, w, 4); // occluded: a thin grey line
  ctx.fillStyle = color;
  ctx.globalAlpha = 0.55;
  let start = null;
  for (let f = 0; f <= n; f += 1) {
    const visible = f < n && !tr.occluded[f];
    if (visible && start === null) start = f;
    if (!visible && start !== null) {
      ctx.fillRect(x(start), 3, x(f) - x(start), 8);
      start = null;
    }
  }
  ctx.globalAlpha = 1;
  for (const kf of tr.keyframes) {
    ctx.fillStyle = kf.kind === 'ENTER' ? '#7bd88f' : kf.kind === 'EXIT' ? '#ff5d73' : '#fff';
    ctx.fillRect(x(kf.t) - 1, 0, 3, 14);
  }
  ctx.fillStyle = '#ff9f1c';
  for (const f of marks ?? []) ctx.fillRect(x(f), 11, Math.max(2, x(f + 1) - x(f)), 3);
  // Where to click next (a yellow notch above) and proposed EXITs (red notches below).
  ctx.fillStyle = '#ffd23f';
  if (hinted?.next_click != null) ctx.fillRect(x(hinted.next_click) - 2, 0, 5, 3);
  ctx.fillStyle = '#ff5d73';
  for (const f of hinted?.exits ?? []) ctx.fillRect(x(f) - 2, 11, 5, 3);
  ctx.fillStyle = '#4cc9f0';
  ctx.fillRect(x(t), 0, 1.5, 14);
}
