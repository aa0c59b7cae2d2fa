// Stage-1 boxes: drawn every `interval` frames, linearly interpolated in between.
// Boxes are {frame: [x0, y0, x1, y1]} in image pixels, as the API stores them.

export function boxFrames(boxes) {
  return Object.keys(boxes).map(Number).sort((a, b) => a - b);
}

/** The box at frame t: {box, drawn} (drawn: a keyed box at t), or null outside the boxes. */
export function boxAt(boxes, t) {
  const frames = boxFrames(boxes);
  if (!frames.length) return null;
  if (boxes[t]) return { box: boxes[t], drawn: true };
  const after = frames.find((f) => f > t);
  const before = [...frames].reverse().find((f) => f < t);
  if (before === undefined || after === undefined) return null;
  const w = (t - before) / (after - before);
  const a = boxes[before];
  const b = boxes[after];
  return { box: a.map((v, i) => v + w * (b[i] - v)), drawn: false };
}

/** Frames that should carry a drawn box: 0, interval, 2*interval, ... and the last frame. */
export function dueFrames(nFrames, interval) {
  const out = [];
  for (let t = 0; t < nFrames; t += interval) out.push(t);
  if (out[out.length - 1] !== nFrames - 1) out.push(nFrames - 1);
  return out;
}

export function missingFrames(boxes, nFrames, interval) {
  return dueFrames(nFrames, interval).filter((t) => !boxes[t]);
}

/** A box from two corners, ordered and clamped to the image. */
export function normalBox(a, b, w, h) {
  const cl = (v, hi) => Math.min(hi, Math.max(0, v));
  return [cl(Math.min(a.x, b.x), w), cl(Math.min(a.y, b.y), h),
    cl(Math.max(a.x, b.x), w), cl(Math.max(a.y, b.y), h)];
}

export function withBox(boxes, t, box) {
  return { ...boxes, [t]: box };
}

export function withoutBox(boxes, t) {
  const out = { ...boxes };
  delete out[t];
  return out;
}
