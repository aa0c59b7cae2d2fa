// Coordinate mapping between the frame canvas (CSS pixels) and image pixels.
//
// Image coordinates follow DESIGN.md: origin at the top-left corner of the top-left pixel,
// so pixel (col, row) covers [col, col+1) x [row, row+1). A view is {scale, ox, oy}:
// canvas = image * scale + offset. At "fit" the canvas box is exactly the image, so a click
// at a fraction of the canvas box is the same fraction of the image.

export const MIN_ZOOM = 1; // relative to fit
export const MAX_ZOOM = 32;

/** CSS size of a canvas that shows a w x h image as large as fits in the container. */
export function fitBox(containerW, containerH, w, h) {
  const s = Math.min(containerW / w, containerH / h);
  return { width: Math.max(1, Math.floor(w * s)), height: Math.max(1, Math.floor(h * s)) };
}

export function fitView(canvasW, canvasH, w, h) {
  const scale = Math.min(canvasW / w, canvasH / h);
  return { scale, ox: (canvasW - w * scale) / 2, oy: (canvasH - h * scale) / 2, fit: scale };
}

export function toImage(view, cx, cy) {
  return { x: (cx - view.ox) / view.scale, y: (cy - view.oy) / view.scale };
}

export function toCanvas(view, x, y) {
  return { x: x * view.scale + view.ox, y: y * view.scale + view.oy };
}

/** Zoom by `factor` keeping the image point under canvas point (cx, cy) where it is. */
export function zoomAt(view, factor, cx, cy, canvasW, canvasH) {
  const zoom = clamp((view.scale * factor) / view.fit, MIN_ZOOM, MAX_ZOOM);
  const scale = zoom * view.fit;
  const p = toImage(view, cx, cy);
  return clampPan({ ...view, scale, ox: cx - p.x * scale, oy: cy - p.y * scale }, canvasW, canvasH);
}

export function pan(view, dx, dy, canvasW, canvasH) {
  return clampPan({ ...view, ox: view.ox + dx, oy: view.oy + dy }, canvasW, canvasH);
}

/** Keep the image covering the canvas when zoomed in (no empty margins to get lost in). */
export function clampPan(view, canvasW, canvasH) {
  const iw = canvasW * (view.scale / view.fit);
  const ih = canvasH * (view.scale / view.fit);
  const ox = iw <= canvasW ? (canvasW - iw) / 2 : clamp(view.ox, canvasW - iw, 0);
  const oy = ih <= canvasH ? (canvasH - ih) / 2 : clamp(view.oy, canvasH - ih, 0);
  return { ...view, ox, oy };
}

/** Centre the view on image point (x, y) if it is outside the middle of the canvas. */
export function follow(view, x, y, canvasW, canvasH, margin = 0.2) {
  const c = toCanvas(view, x, y);
  const inside = c.x > canvasW * margin && c.x < canvasW * (1 - margin)
    && c.y > canvasH * margin && c.y < canvasH * (1 - margin);
  if (inside) return view;
  return clampPan({ ...view, ox: canvasW / 2 - x * view.scale, oy: canvasH / 2 - y * view.scale },
    canvasW, canvasH);
}

export function zoomLevel(view) {
  return view.scale / view.fit;
}

export function clamp(v, lo, hi) {
  return Math.min(hi, Math.max(lo, v));
}

/** Clamp an image point into the image, where keyframes must lie. */
export function clampToImage(p, w, h) {
  return { x: clamp(p.x, 0, w), y: clamp(p.y, 0, h) };
}
