// Fakes the node tests share: timers that run only when told.

/** setTimeout/clearTimeout that run nothing until `fire` (the oldest) or `flush`. */
export function fakeTimers() {
  const pending = new Map();
  let next = 1;
  return {
    waits: [],
    setTimeout(fn, ms) { this.waits.push(ms); pending.set(next, fn); return next++; },
    clearTimeout(id) { pending.delete(id); },
    get scheduled() { return pending.size; },
    /** Run the oldest scheduled callback and let it settle. */
    async fire() {
      const [[id, fn]] = pending;
      pending.delete(id);
      await fn();
      await new Promise((r) => { setImmediate(r); }); // what it chained (a poll's end)
    },
  };
}
