// Coordinate mapping between the frame canvas (CSS pixels) and image pixels.
//
// Image coordinates follow DESIGN.md: origin at the top-left corner of the top-left pixel,
// so pixel (col, row) covers [col, col+1) x [row, row+1). A view is {sx, sy, ox, oy}:
// canvas = image * (sx, sy) + offset. At "fit" the canvas box is exactly the image, so a click
// at a fraction of the canvas box is the same fraction of the image.

export const MIN_ZOOM = 1; // relative to fit
export const MAX_ZOOM = 32;

/** CSS size of a canvas that shows a w x h image as large as fits in the container. */
export function fitBox(containerW, containerH, w, h) {
  const s = Math.min(containerW / w, containerH / h);
  return { width: Math.max(1, Math.floor(w * s)), height: Math.max(1, Math.floor(h * s)) };
}

/**
 * The fitted view. The canvas box is rounded to whole CSS pixels, so x and y get their own
 * scale (they differ by well under 0.1%) and the box edges stay exactly the image edges.
 */
export function fitView(canvasW, canvasH, w, h) {
  const sx = canvasW / w;
  const sy = canvasH / h;
  return { sx, sy, ox: 0, oy: 0, fit: { sx, sy } };
}

export function toImage(view, cx, cy) {
  return { x: (cx - view.ox) / view.sx, y: (cy - view.oy) / view.sy };
}

export function toCanvas(view, x, y) {
  return { x: x * view.sx + view.ox, y: y * view.sy + view.oy };
}

/** Zoom by `factor` keeping the image point under canvas point (cx, cy) where it is. */
export function zoomAt(view, factor, cx, cy, canvasW, canvasH) {
  const zoom = clamp(zoomLevel(view) * factor, MIN_ZOOM, MAX_ZOOM);
  const sx = zoom * view.fit.sx;
  const sy = zoom * view.fit.sy;
  const p = toImage(view, cx, cy);
  return clampPan({ ...view, sx, sy, ox: cx - p.x * sx, oy: cy - p.y * sy }, canvasW, canvasH);
}

export function pan(view, dx, dy, canvasW, canvasH) {
  return clampPan({ ...view, ox: view.ox + dx, oy: view.oy + dy }, canvasW, canvasH);
}

/** Keep the image covering the canvas when zoomed in (no empty margins to get lost in). */
export function clampPan(view, canvasW, canvasH) {
  const iw = canvasW * zoomLevel(view);
  const ih = canvasH * zoomLevel(view);
  const ox = iw <= canvasW ? (canvasW - iw) / 2 : clamp(view.ox, canvasW - iw, 0);
  const oy = ih <= canvasH ? (canvasH - ih) / 2 : clamp(view.oy, canvasH - ih, 0);
  return { ...view, ox, oy };
}

export function zoomLevel(view) {
  return view.sx / view.fit.sx;
}

export function clamp(v, lo, hi) {
  return Math.min(hi, Math.max(lo, v));
}

/** Clamp an image point into the image, where keyframes must lie. */
export function clampToImage(p, w, h) {
  return { x: clamp(p.x, 0, w), y: clamp(p.y, 0, h) };
}
