// The frame canvas: draws the current frame and the scene's overlays, maps pointer input
// to image coordinates, and owns zoom and pan (the view transform is display state only).
//
// Events (bind): click {x, y}; dragkey {t, x, y, done}; box {box, done, handle}; select
// {kind, key}; hover {x, y} | null; zoom.

import { clampToImage, fitBox, fitView, pan, toCanvas, toImage, zoomAt, zoomLevel }
  from '../lib/view.js';
import { normalBox } from '../lib/boxes.js';
import { drawBox, drawTrack } from './draw.js';

const DRAG_PX = 4;
const HIT_PX = 10;

export class FrameView {
  constructor({ canvas, stage, loupe, hud }) {
    Object.assign(this, { canvas, stage, loupe, hud });
    this.ctx = canvas.getContext('2d');
    this.handlers = {};
    this.scene = null;
    this.view = null;
    this.size = { width: 1, height: 1 };
    this.gesture = null;
    this.hover = null;
    this.frameRequested = false;
    new ResizeObserver(() => this.resize()).observe(stage);
    canvas.addEventListener('pointerdown', (e) => this.down(e));
    canvas.addEventListener('pointermove', (e) => this.move(e));
    canvas.addEventListener('pointerup', (e) => this.up(e));
    canvas.addEventListener('pointercancel', () => { this.gesture = null; });
    canvas.addEventListener('pointerleave', () => { this.hover = null; this.invalidate(); });
    canvas.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
  }

  bind(event, handler) { this.handlers[event] = handler; }

  fire(event, detail) { this.handlers[event]?.(detail); }

  /** scene: {image, width, height, t, mode, readOnly, display, tracks, objects, compare} */
  render(scene) {
    const sizeChanged = !this.scene || this.scene.width !== scene.width
      || this.scene.height !== scene.height;
    this.scene = scene;
    if (sizeChanged) this.resize();
    this.invalidate();
  }

  resize() {
    if (!this.scene) return;
    const { width, height } = this.scene;
    const box = fitBox(this.stage.clientWidth, this.stage.clientHeight, width, height);
    const dpr = window.devicePixelRatio || 1;
    this.canvas.style.width = `${box.width}px`;
    this.canvas.style.height = `${box.height}px`;
    this.canvas.width = Math.round(box.width * dpr);
    this.canvas.height = Math.round(box.height * dpr);
    // Keep the zoom and the image point at the centre when the window changes size.
    const zoom = this.view ? zoomLevel(this.view) : 1;
    const centre = this.view && toImage(this.view, this.size.width / 2, this.size.height / 2);
    this.size = box;
    this.view = fitView(box.width, box.height, width, height);
    if (centre && zoom > 1) {
      this.view = zoomAt(this.view, zoom, box.width / 2, box.height / 2, box.width, box.height);
      const c = toCanvas(this.view, centre.x, centre.y);
      this.view = pan(this.view, box.width / 2 - c.x, box.height / 2 - c.y, box.width, box.height);
    }
    this.invalidate();
    this.fire('zoom', this.zoom());
  }

  zoom() { return this.view ? zoomLevel(this.view) : 1; }

  zoomBy(factor, at = null) {
    if (!this.view) return;
    const c = at ?? { x: this.size.width / 2, y: this.size.height / 2 };
    this.view = zoomAt(this.view, factor, c.x, c.y, this.size.width, this.size.height);
    this.invalidate();
    this.fire('zoom', this.zoom());
  }

  fit() {
    if (!this.scene) return;
    this.view = fitView(this.size.width, this.size.height, this.scene.width, this.scene.height);
    this.invalidate();
    this.fire('zoom', 1);
  }

  /** Centre on image point (x, y), zooming in to `minZoom` first. */
  centreOn(x, y, minZoom = 2) {
    if (this.zoom() < minZoom) this.zoomBy(minZoom / this.zoom());
    const c = toCanvas(this.view, x, y);
    this.view = pan(this.view, this.size.width / 2 - c.x, this.size.height / 2 - c.y,
      this.size.width, this.size.height);
    this.invalidate();
  }

  invalidate() {
    if (this.frameRequested) return;
    this.frameRequested = true;
    requestAnimationFrame(() => {
      this.frameRequested = false;
      this.draw();
    });
  }

  // --- pointer input ----------------------------------------------------------------------
  local(e) {
    const r = this.canvas.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  imagePoint(c) {
    const p = toImage(this.view, c.x, c.y);
    return clampToImage(p, this.scene.width, this.scene.height);
  }

  down(e) {
    if (!this.scene || !this.view) return;
    this.canvas.setPointerCapture(e.pointerId);
    const c = this.local(e);
    const panOnly = e.button !== 0 || this.scene.readOnly;
    const hit = panOnly ? null : this.hitTest(c);
    this.gesture = { start: c, last: c, moved: false, button: e.button, hit, panOnly };
  }

  move(e) {
    if (!this.scene || !this.view) return;
    const c = this.local(e);
    this.hover = this.imagePoint(c);
    this.fire('hover', this.hover);
    const g = this.gesture;
    if (!g) {
      this.canvas.classList.toggle('over-key', Boolean(!this.scene.readOnly && this.hitTest(c)));
      this.invalidate();
      return;
    }
    if (!g.moved && Math.hypot(c.x - g.start.x, c.y - g.start.y) < DRAG_PX) return;
    g.moved = true;
    const p = this.imagePoint(c);
    if (g.hit?.type === 'keyframe') this.fire('dragkey', { t: g.hit.t, ...p, done: false });
    else if (g.hit?.type === 'box') this.fire('box', { ...this.adjustBox(g.hit, p), done: false });
    else if (this.scene.mode === 'objects' && !g.panOnly) {
      this.fire('box', { box: normalBox(this.imagePoint(g.start), p, this.scene.width,
        this.scene.height), done: false });
    } else {
      this.canvas.classList.add('panning');
      this.view = pan(this.view, c.x - g.last.x, c.y - g.last.y, this.size.width,
        this.size.height);
    }
    g.last = c;
    this.invalidate();
  }

  up(e) {
    const g = this.gesture;
    this.gesture = null;
    this.canvas.classList.remove('panning');
    if (!g || !this.scene) return;
    const c = this.local(e);
    const p = this.imagePoint(c);
    if (!g.moved) {
      if (g.panOnly) return;
      if (this.scene.mode === 'objects') this.fire('pick', p);
      else this.fire('click', p);
      return;
    }
    if (g.hit?.type === 'keyframe') this.fire('dragkey', { t: g.hit.t, ...p, done: true });
    else if (g.hit?.type === 'box') this.fire('box', { ...this.adjustBox(g.hit, p), done: true });
    else if (this.scene.mode === 'objects' && !g.panOnly) {
      const box = normalBox(this.imagePoint(g.start), p, this.scene.width, this.scene.height);
      if (box[2] - box[0] >= 1 && box[3] - box[1] >= 1) this.fire('box', { box, done: true });
    }
  }

  wheel(e) {
    e.preventDefault();
    this.zoomBy(1.2 ** (-Math.sign(e.deltaY)), this.local(e));
  }

  /** What is under canvas point c: the selected track's keyframe on this frame, or a box. */
  hitTest(c) {
    const s = this.scene;
    if (s.mode === 'points') {
      const track = s.tracks.find((tr) => tr.selected);
      const kf = track?.keyframes.find((k) => k.t === s.t);
      if (!kf) return null;
      const k = toCanvas(this.view, kf.x, kf.y);
      return Math.hypot(k.x - c.x, k.y - c.y) <= HIT_PX ? { type: 'keyframe', t: kf.t } : null;
    }
    const obj = s.objects.find((o) => o.selected && o.box?.drawn);
    if (!obj) return null;
    const [x0, y0, x1, y1] = obj.box.box;
    const a = toCanvas(this.view, x0, y0);
    const b = toCanvas(this.view, x1, y1);
    const near = (u, v) => Math.abs(u - v) <= HIT_PX;
    const corner = { left: near(c.x, a.x), right: near(c.x, b.x), top: near(c.y, a.y),
      bottom: near(c.y, b.y) };
    const inside = c.x > a.x && c.x < b.x && c.y > a.y && c.y < b.y;
    if ((corner.left || corner.right) && (corner.top || corner.bottom)) {
      return { type: 'box', box: obj.box.box, corner, start: this.imagePoint(c) };
    }
    if (inside) return { type: 'box', box: obj.box.box, corner: null, start: this.imagePoint(c) };
    return null;
  }

  adjustBox(hit, p) {
    const [x0, y0, x1, y1] = hit.box;
    const { width: w, height: h } = this.scene;
    if (!hit.corner) {
      const dx = Math.min(Math.max(p.x - hit.start.x, -x0), w - x1);
      const dy = Math.min(Math.max(p.y - hit.start.y, -y0), h - y1);
      return { box: [x0 + dx, y0 + dy, x1 + dx, y1 + dy] };
    }
    const a = { x: hit.corner.left ? p.x : x0, y: hit.corner.top ? p.y : y0 };
    const b = { x: hit.corner.right ? p.x : x1, y: hit.corner.bottom ? p.y : y1 };
    return { box: normalBox(a, b, w, h) };
  }

  // --- drawing ----------------------------------------------------------------------------
  draw() {
    const s = this.scene;
    if (!s || !this.view) return;
    const ctx = this.ctx;
    const dpr = this.canvas.width / this.size.width;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#0b0c0e';
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (drawable(s.image)) {
      const { sx, sy, ox, oy } = this.view;
      ctx.setTransform(dpr * sx, 0, 0, dpr * sy, dpr * ox, dpr * oy);
      ctx.imageSmoothingEnabled = sx < 3;
      ctx.filter = `brightness(${s.display.brightness}) contrast(${s.display.contrast})`;
      ctx.drawImage(s.image, 0, 0, s.width, s.height);
      ctx.filter = 'none';
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const map = (x, y) => toCanvas(this.view, x, y);
    if (s.mode === 'objects') {
      for (const o of s.objects) if (o.box) drawBox(ctx, map, o, { selected: o.selected });
      if (s.draftBox) drawBox(ctx, map, { ...s.draftBox, color: '#fff' }, { selected: true });
    }
    if (s.compare) drawTrack(ctx, map, s.compare, s.t, { selected: true, dashed: true });
    for (const tr of s.tracks) if (!tr.selected) drawTrack(ctx, map, tr, s.t, { selected: false });
    const sel = s.tracks.find((tr) => tr.selected);
    if (sel) drawTrack(ctx, map, sel, s.t, { selected: true });
    this.drawLoupe();
  }

  drawLoupe() {
    const s = this.scene;
    const show = s.display.magnifier && this.hover && drawable(s.image);
    this.loupe.hidden = !show;
    if (!show) return;
    const ctx = this.loupe.getContext('2d');
    const size = this.loupe.width;
    const zoom = Math.max(8, this.view.sx * 4);
    const { x, y } = this.hover;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#000';
    ctx.fillRect(0, 0, size, size);
    ctx.imageSmoothingEnabled = false;
    ctx.setTransform(zoom, 0, 0, zoom, size / 2 - x * zoom, size / 2 - y * zoom);
    ctx.filter = `brightness(${s.display.brightness}) contrast(${s.display.contrast})`;
    ctx.drawImage(s.image, 0, 0, s.width, s.height);
    ctx.filter = 'none';
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    const sel = s.tracks.find((tr) => tr.selected);
    const p = sel?.points[s.t];
    if (p && s.mode === 'points') {
      ctx.strokeStyle = sel.color;
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(size / 2 + (p[0] - x) * zoom, size / 2 + (p[1] - y) * zoom, 6, 0, Math.PI * 2);
      ctx.stroke();
    }
    ctx.strokeStyle = '#fff';
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(size / 2, 0); ctx.lineTo(size / 2, size / 2 - 4);
    ctx.moveTo(size / 2, size / 2 + 4); ctx.lineTo(size / 2, size);
    ctx.moveTo(0, size / 2); ctx.lineTo(size / 2 - 4, size / 2);
    ctx.moveTo(size / 2 + 4, size / 2); ctx.lineTo(size, size / 2);
    ctx.stroke();
  }
}

/** An image that can still be drawn: a closed ImageBitmap (the workspace closes its frames
 * when the video page is left, while a last redraw may still be on its way) has no size. */
function drawable(image) {
  return Boolean(image && image.width && image.height);
}
