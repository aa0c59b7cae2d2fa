// One strip per track: visible spans, occluded spans, keyframes, the current frame, and on
// the reviewed track its suspicious frames (orange marks below). Events: select key, seek t.

import { clear, colorOf, h } from '../lib/dom.js';

export class TimelineView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render({ tracks, selected, t, n, suspicious = null }) {
    clear(this.root);
    for (const tr of tracks) {
      const marks = suspicious?.key === tr.key ? suspicious.frames : null;
      const canvas = h('canvas', { dataset: { testid: 'timeline-strip',
        ...(marks ? { suspicious: marks.join(',') } : {}) } });
      const row = h('div', { class: `timeline-row${tr.key === selected ? ' selected' : ''}` },
        h('span', { class: 'name' }, tr.tag || (tr.id ? `track ${tr.id}` : 'new track')), canvas);
      canvas.addEventListener('pointerdown', (e) => {
        const r = canvas.getBoundingClientRect();
        this.handlers.select?.(tr.key);
        this.handlers.seek?.(Math.floor(((e.clientX - r.left) / r.width) * n));
      });
      this.root.append(row);
      requestAnimationFrame(() => strip(canvas, tr, t, n, marks));
    }
  }
}

function strip(canvas, tr, t, n, marks) {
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
  ctx.fillStyle = '#4cc9f0';
  ctx.fillRect(x(t), 0, 1.5, 14);
}
