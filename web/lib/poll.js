// The one way the client polls (a video's ingest and flow, a job, the exports, a held task's
// lease): call `check` every `every` ms until it says stop or the poll is cancelled.
//
// `check` resolves true to go on and false to stop. A rejection is a failed check: the wait
// before the next one doubles (up to `maxWait`) until a check succeeds again, and after
// `giveUpAfter` failures in a row the poll stops and `done` rejects with the last error.
// The first check comes one wait after the start (the caller has just fetched the state).

export function poll(check, { every, maxWait = every * 8, giveUpAfter = Infinity,
  timers = globalThis } = {}) {
  let timer = null;
  let cancelled = false;
  let failures = 0;
  let settle;
  const done = new Promise((resolve, reject) => { settle = { resolve, reject }; });
  const schedule = () => {
    const wait = Math.min(maxWait, every * 2 ** failures);
    timer = timers.setTimeout(run, wait);
  };
  const run = async () => {
    timer = null;
    let more;
    try {
      more = await check();
      failures = 0;
    } catch (err) {
      failures += 1;
      if (failures >= giveUpAfter) {
        settle.reject(err);
        return;
      }
      more = true;
    }
    if (cancelled) return;
    if (more) schedule();
    else settle.resolve('stopped');
  };
  schedule();
  return {
    /** Stop without another check; `done` resolves 'cancelled'. */
    cancel() {
      if (cancelled) return;
      cancelled = true;
      timers.clearTimeout(timer);
      settle.resolve('cancelled');
    },
    /** Resolves 'stopped' (check said so) or 'cancelled'; rejects when it gave up. */
    done,
  };
}
