// Keyframe editing rules: pure functions from a keyframe list to a new one.
//
// A track is a list of {t, x, y, kind} with kind ENTER | MOVE | EXIT, in image pixels.
// Segments are `ENTER (MOVE)* EXIT?`; only the last may lack EXIT; a one-frame segment has
// ENTER and EXIT on the same frame (DESIGN.md, "HTTP API"). Every function here returns a
// new, sorted, grammatical list and never mutates its input, so edits can be replayed on
// another revision after a conflict (see sync.js).

const ORDER = { ENTER: 0, MOVE: 1, EXIT: 2 };

export function sortKeyframes(kfs) {
  return [...kfs].sort((a, b) => a.t - b.t || ORDER[a.kind] - ORDER[b.kind]);
}

/** Visible segments: [{start, end, closed, keyframes}]; `end` is null for an open segment. */
export function segments(kfs) {
  const out = [];
  let current = null;
  for (const kf of sortKeyframes(kfs)) {
    if (kf.kind === 'ENTER' || current === null) {
      current = { start: kf.t, end: null, closed: false, keyframes: [] };
      out.push(current);
    }
    current.keyframes.push(kf);
    if (kf.kind === 'EXIT') {
      current.end = kf.t;
      current.closed = true;
      current = null;
    }
  }
  return out;
}

/** The segment visible at frame t, or null when the point is occluded there. */
export function segmentAt(kfs, t) {
  return segments(kfs).find((s) => s.start <= t && (s.end === null || t <= s.end)) ?? null;
}

export function keyframesAt(kfs, t) {
  return kfs.filter((kf) => kf.t === t);
}

/** What a click at frame t would do: 'move' (a keyframe is there), 'MOVE' or 'ENTER'. */
export function clickEffect(kfs, t) {
  if (keyframesAt(kfs, t).length) return 'move';
  return segmentAt(kfs, t) ? 'MOVE' : 'ENTER';
}

/**
 * A click at (t, x, y). On a frame with keyframes they move there; inside a visible segment
 * it adds a MOVE; in an occluded stretch it adds an ENTER, and the segment that starts next
 * is joined to the new one (its ENTER becomes a MOVE), since the point is visible from t on.
 */
export function click(kfs, t, x, y) {
  const effect = clickEffect(kfs, t);
  if (effect === 'move') {
    return sortKeyframes(kfs.map((kf) => (kf.t === t ? { ...kf, x, y } : kf)));
  }
  if (effect === 'MOVE') return sortKeyframes([...kfs, { t, x, y, kind: 'MOVE' }]);
  return sortKeyframes([...joinNext(kfs, t), { t, x, y, kind: 'ENTER' }]);
}

/** Drop the role of the ENTER that follows frame t so its segment continues an earlier one. */
function joinNext(kfs, t) {
  const next = sortKeyframes(kfs).find((kf) => kf.t > t);
  if (!next || next.kind !== 'ENTER') return kfs;
  if (isOneFrame(kfs, next)) return kfs.filter((kf) => kf !== next);
  return kfs.map((kf) => (kf === next ? { ...kf, kind: 'MOVE' } : kf));
}

function isOneFrame(kfs, enter) {
  return kfs.some((kf) => kf.t === enter.t && kf.kind === 'EXIT');
}

/**
 * Mark frame t as the last visible frame of its segment; (x, y) is used when no keyframe is
 * at t (pass the dense position there). MOVEs of the segment after t start a new segment
 * that keeps the old EXIT; with none left the old EXIT is superseded. Returns null when t is
 * not inside a visible segment.
 */
export function exitAt(kfs, t, x, y) {
  const seg = segmentAt(kfs, t);
  if (!seg) return null;
  if (seg.end === t) return sortKeyframes(kfs);
  const out = kfs.filter((kf) => !seg.keyframes.includes(kf) || kf.t < t);
  const here = seg.keyframes.find((kf) => kf.t === t);
  if (here?.kind === 'ENTER') out.push(here, { t, x: here.x, y: here.y, kind: 'EXIT' });
  else if (here) out.push({ ...here, kind: 'EXIT' });
  else out.push({ t, x, y, kind: 'EXIT' });
  const moves = seg.keyframes.filter((kf) => kf.t > t && kf.kind === 'MOVE');
  if (moves.length) {
    out.push({ ...moves[0], kind: 'ENTER' }, ...moves.slice(1));
    const oldExit = seg.keyframes.find((kf) => kf.kind === 'EXIT');
    if (oldExit) out.push(oldExit);
  }
  return sortKeyframes(out);
}

/**
 * Delete the keyframe(s) at frame t. A MOVE goes; an ENTER hands its role to the next MOVE
 * of its segment (a segment left with only its EXIT goes too); an EXIT joins its segment to
 * the next one (or leaves it open); a one-frame segment goes entirely. Nothing at t: no change.
 */
export function deleteAt(kfs, t) {
  const sorted = sortKeyframes(kfs);
  const here = keyframesAt(sorted, t);
  if (!here.length) return sorted;
  if (here.length === 2) return sorted.filter((kf) => kf.t !== t);
  const [gone] = here;
  const rest = sorted.filter((kf) => kf !== gone);
  if (gone.kind === 'MOVE') return rest;
  if (gone.kind === 'EXIT') return sortKeyframes(joinNext(rest, t));
  const next = rest.find((kf) => kf.t > t);
  if (!next || next.kind === 'ENTER') return rest;
  if (next.kind === 'EXIT') return rest.filter((kf) => kf !== next);
  return rest.map((kf) => (kf === next ? { ...kf, kind: 'ENTER' } : kf));
}

/**
 * Move the keyframe(s) at frame `from` to frame `to`, same position, as a drag along the
 * timeline does. It stays between its neighbours (so the segments keep their grammar); null
 * when there is nothing at `from`, `to` is not strictly between them, or it would not move.
 */
export function retime(kfs, from, to) {
  const sorted = sortKeyframes(kfs);
  if (from === to || !keyframesAt(sorted, from).length) return null;
  const before = sorted.filter((kf) => kf.t < from).at(-1);
  const after = sorted.find((kf) => kf.t > from);
  if (to < 0 || (before && to <= before.t) || (after && to >= after.t)) return null;
  return sortKeyframes(sorted.map((kf) => (kf.t === from ? { ...kf, t: to } : kf)));
}

/** Linear dense track, as the server computes it without flow: {points, occluded}. */
export function linearDense(kfs, nFrames) {
  const points = new Array(nFrames).fill(null);
  const occluded = new Array(nFrames).fill(true);
  for (const seg of segments(kfs)) {
    const k = seg.keyframes;
    for (let i = 0; i + 1 < k.length; i += 1) {
      const a = k[i];
      const b = k[i + 1];
      for (let t = a.t; t <= b.t; t += 1) {
        const w = b.t === a.t ? 0 : (t - a.t) / (b.t - a.t);
        points[t] = [a.x + w * (b.x - a.x), a.y + w * (b.y - a.y)];
      }
    }
    const last = k[k.length - 1];
    const end = seg.closed ? last.t : nFrames - 1;
    for (let t = last.t; t <= end && t < nFrames; t += 1) points[t] = [last.x, last.y];
    for (let t = seg.start; t <= end && t < nFrames; t += 1) occluded[t] = false;
  }
  return { points, occluded };
}

/** Check the grammar; returns null when valid, else a message naming the keyframe. */
export function grammarError(kfs) {
  let open = null;
  let prev = null;
  for (const kf of sortKeyframes(kfs)) {
    if (kf.kind === 'ENTER') {
      if (open) return `ENTER at t=${kf.t} while the segment from t=${open.t} has no EXIT`;
      if (prev && prev.t === kf.t) return `ENTER at t=${kf.t} shares a frame with ${prev.kind}`;
      open = kf;
    } else {
      if (!open) return `${kf.kind} at t=${kf.t} is outside a segment`;
      const oneFrame = kf.kind === 'EXIT' && prev === open;
      if (prev.t === kf.t && !oneFrame) return `${kf.kind} at t=${kf.t} shares a frame`;
      if (kf.kind === 'EXIT') open = null;
    }
    prev = kf;
  }
  return null;
}

/** Frames of keyframes, sorted and unique: for jumping to the previous / next one. */
export function keyframeTimes(kfs) {
  return [...new Set(kfs.map((kf) => kf.t))].sort((a, b) => a - b);
}
