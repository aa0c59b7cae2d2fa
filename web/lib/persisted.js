// What the client keeps in localStorage, each under its name as one compact record with a
// version (`v`): the session (its token and user) and the preferences (playback speed, the
// step size, the magnifier). A record that is missing, unreadable or of another version reads
// as absent, and preferences fall back field by field to their defaults: an old browser's
// storage never breaks the page. Bump a version when its record's meaning changes.

export const SESSION = { name: 'tapvid.session', version: 1 };
export const PREFS = { name: 'tapvid.prefs', version: 1 };

export const DEFAULT_PREFS = Object.freeze({ speed: 1, step: 10, magnifier: true });

/** The fields of the record `name` if it has `version`, else null. Never throws. */
export function load(storage, { name, version }) {
  try {
    const record = JSON.parse(storage?.getItem(name) ?? 'null');
    if (record === null || typeof record !== 'object' || record.v !== version) return null;
    const { v, ...fields } = record;
    return fields;
  } catch {
    return null;
  }
}

/** Store `value` as the record `name` with its version; null removes it. */
export function save(storage, { name, version }, value) {
  if (value === null) storage?.removeItem(name);
  else storage?.setItem(name, JSON.stringify({ v: version, ...value }));
}

/** The stored preferences, each field checked, with the defaults where one is not usable. */
export function loadPrefs(storage) {
  const saved = load(storage, PREFS) ?? {};
  const usable = {
    speed: Number.isFinite(saved.speed) && saved.speed > 0,
    step: Number.isInteger(saved.step) && saved.step >= 1,
    magnifier: typeof saved.magnifier === 'boolean',
  };
  return Object.fromEntries(Object.entries(DEFAULT_PREFS)
    .map(([key, fallback]) => [key, usable[key] ? saved[key] : fallback]));
}

export function savePrefs(storage, { speed, step, magnifier }) {
  save(storage, PREFS, { speed, step, magnifier });
}
