// Play panel, frame text and scrubber (with the cached frames drawn above it).
// Events: seek t, step delta, play, first, last, speed, stepSize, display changes, fit.

import { percent } from '../lib/format.js';

export class PlayerView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    const q = (s) => root.querySelector(s);
    this.el = {
      index: q('#frame-index'), last: q('#frame-last-index'), play: q('#frame-play'),
      scrubber: q('#scrubber'), scrub: q('#scrub-canvas'), speed: q('#speed'), step: q('#step'),
      back: q('#frame-back-step'), fwd: q('#frame-fwd-step'), brightness: q('#brightness'),
      contrast: q('#contrast'), zoom: q('#zoom-fit'),
    };
    const on = (sel, ev, fn) => q(sel).addEventListener(ev, fn);
    on('#frame-first', 'click', () => this.fire('first'));
    on('#frame-last', 'click', () => this.fire('last'));
    on('#frame-prev', 'click', () => this.fire('step', -1));
    on('#frame-next', 'click', () => this.fire('step', 1));
    on('#frame-back-step', 'click', () => this.fire('step', -this.stepSize));
    on('#frame-fwd-step', 'click', () => this.fire('step', this.stepSize));
    on('#frame-play', 'click', () => this.fire('play'));
    on('#zoom-fit', 'click', () => this.fire('fit'));
    on('#scrubber', 'input', (e) => this.fire('seek', Number(e.target.value)));
    on('#speed', 'change', (e) => this.fire('speed', Number(e.target.value)));
    on('#step', 'change', (e) => this.fire('stepSize', Number(e.target.value)));
    on('#brightness', 'input', (e) => this.fire('display', { brightness: Number(e.target.value) }));
    on('#contrast', 'input', (e) => this.fire('display', { contrast: Number(e.target.value) }));
    // Controls hand the keyboard back to the shortcuts once used.
    for (const b of root.querySelectorAll('button')) b.addEventListener('mouseup', () => b.blur());
    on('#step', 'keydown', (e) => { if (e.key === 'Enter' || e.key === 'Escape') e.target.blur(); });
    for (const sel of ['#speed', '#scrubber', '#brightness', '#contrast']) {
      on(sel, 'change', (e) => e.target.blur());
    }
    this.stepSize = 10;
  }

  bind(event, handler) { this.handlers[event] = handler; }

  fire(event, detail) { this.handlers[event]?.(detail); }

  render({ t, n, playing, speed, step, display }) {
    this.stepSize = step;
    this.el.index.textContent = String(t);
    this.el.last.textContent = String(n - 1);
    this.el.play.textContent = playing ? '❚❚' : '▶';
    this.el.scrubber.max = String(n - 1);
    this.el.scrubber.value = String(t);
    this.el.speed.value = String(speed);
    if (document.activeElement !== this.el.step) this.el.step.value = String(step);
    this.el.back.textContent = `−${step}`;
    this.el.fwd.textContent = `+${step}`;
    this.el.brightness.value = String(display.brightness);
    this.el.contrast.value = String(display.contrast);
  }

  renderZoom(zoom) {
    this.el.zoom.textContent = zoom > 1.001 ? `${percent(zoom)} · fit` : 'fit';
  }

  /** Cached frames as a thin bar above the scrubber. */
  renderCache(runs, n, t) {
    const c = this.el.scrub;
    const w = c.clientWidth;
    if (!w) return;
    c.width = w;
    c.height = 8;
    const ctx = c.getContext('2d');
    ctx.clearRect(0, 0, w, 8);
    ctx.fillStyle = '#2f6b3c';
    const x = (f) => (f / Math.max(1, n)) * w;
    for (const [a, b] of runs) ctx.fillRect(x(a), 2, Math.max(1, x(b + 1) - x(a)), 3);
    ctx.fillStyle = '#4cc9f0';
    ctx.fillRect(x(t), 0, Math.max(2, x(t + 1) - x(t)), 8);
  }
}
