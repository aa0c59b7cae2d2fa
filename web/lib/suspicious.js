// Suspicious frames of a track under review: where the dense track changed most against
// the previous revision, where its visibility changed, and where neighbouring frames
// disagree (a second difference far above the track's own median). Pure functions.

export const DEFAULTS = {
  changePx: 2, // per-frame displacement against the previous revision above this
  jerkFactor: 6, // second difference above this many times the track's median ...
  jerkMinPx: 3, // ... and above this many pixels (a straight track has a median of 0)
};

const dist = (p, q) => Math.hypot(q[0] - p[0], q[1] - p[1]);

/** Frames where `points` moved more than `changePx` from `previous` (both visible) or where
 * one of them is occluded and the other not. Empty without a previous revision. */
export function changedFrames(points, previous, { changePx = DEFAULTS.changePx } = {}) {
  if (!previous) return [];
  const out = [];
  const n = Math.min(points.length, previous.length);
  for (let t = 0; t < n; t += 1) {
    const p = points[t];
    const q = previous[t];
    if ((p == null) !== (q == null) || (p && q && dist(p, q) > changePx)) out.push(t);
  }
  return out;
}

/** `|p[t+1] - 2 p[t] + p[t-1]|` per frame (null where a neighbour or the frame is occluded,
 * and on the first and last frame). */
export function secondDifferences(points) {
  return points.map((p, t) => {
    const a = points[t - 1];
    const b = points[t + 1];
    if (!p || !a || !b) return null;
    return Math.hypot(b[0] - 2 * p[0] + a[0], b[1] - 2 * p[1] + a[1]);
  });
}

function median(values) {
  if (!values.length) return 0;
  const s = [...values].sort((x, y) => x - y);
  const m = Math.floor(s.length / 2);
  return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
}

/** Frames whose second difference exceeds both `jerkFactor` times the track's median and
 * `jerkMinPx`. */
export function jerkyFrames(points, { jerkFactor = DEFAULTS.jerkFactor,
  jerkMinPx = DEFAULTS.jerkMinPx } = {}) {
  const d = secondDifferences(points);
  const limit = Math.max(jerkFactor * median(d.filter((v) => v !== null)), jerkMinPx);
  const out = [];
  d.forEach((v, t) => { if (v !== null && v > limit) out.push(t); });
  return out;
}

/** Sorted, distinct, integer frames of several lists (those outside 0..n-1 dropped when n
 * is given). */
export function mergeFrames(lists, n = Infinity) {
  const all = new Set();
  for (const list of lists) {
    for (const t of list ?? []) if (Number.isInteger(t) && t >= 0 && t < n) all.add(t);
  }
  return [...all].sort((a, b) => a - b);
}

/** Every suspicious frame of a track: changed against `previous` (dense points of the
 * previous revision, or null) or jerky. */
export function suspiciousFrames(points, previous = null, options = {}) {
  return mergeFrames([changedFrames(points, previous, options), jerkyFrames(points, options)],
    points.length);
}

/** The model's suspicious frames merged into `frames`: `score` is the answer of
 * `GET /api/tracks/{id}/score` (or null when the track has no score). */
export function mergeModelFrames(frames, score, n = Infinity) {
  return score?.suspicious_frames ? mergeFrames([frames, score.suspicious_frames], n) : frames;
}

/** The next (direction > 0) or previous suspicious frame from `t`, or null. */
export function nextFrame(frames, t, direction) {
  if (direction > 0) return frames.find((f) => f > t) ?? null;
  for (let i = frames.length - 1; i >= 0; i -= 1) if (frames[i] < t) return frames[i];
  return null;
}
