// Which frames to fetch, in which order, and which cached frames to drop.

/**
 * Frames around `t` by priority: t first, then alternately ahead (in `direction`) and behind,
 * ahead weighted `ahead / behind` times as much. Only frames in [0, n).
 */
export function prefetchOrder(t, n, { ahead = 30, behind = 10, direction = 1 } = {}) {
  const items = [];
  for (let d = 1; d <= ahead; d += 1) items.push({ f: t + d * direction, cost: d / ahead });
  for (let d = 1; d <= behind; d += 1) items.push({ f: t - d * direction, cost: d / behind });
  items.sort((a, b) => a.cost - b.cost);
  const out = [t];
  for (const { f } of items) if (f >= 0 && f < n) out.push(f);
  return out.filter((f) => f >= 0 && f < n);
}

/** Cached frames to drop so that at most `capacity` remain: farthest from `t` first. */
export function evictions(cached, t, capacity) {
  if (cached.length <= capacity) return [];
  const byDistance = [...cached].sort((a, b) => Math.abs(b - t) - Math.abs(a - t));
  return byDistance.slice(0, cached.length - capacity);
}

/** How many decoded frames fit a memory budget (RGBA bitmaps), within sane bounds. */
export function cacheCapacity(width, height, budgetBytes = 768 * 2 ** 20) {
  const perFrame = Math.max(1, width * height * 4);
  return Math.max(24, Math.min(600, Math.floor(budgetBytes / perFrame)));
}
