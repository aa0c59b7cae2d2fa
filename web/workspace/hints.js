// Hints on the selected track (assist/hints.py): the frame to check next and the proposed
// EXITs. They follow the track as saved: asked for again when another track is selected or
// the selected one has a new saved revision; best effort, as previews are.

/** The frame a hint points to: the next click ('next') or the first proposed EXIT at or
 * after t ('exit', else the first one); null when there is none. */
export function hintTarget(hints, which, t) {
  if (which === 'next') return hints.next_click ?? null;
  return hints.exits.find((f) => f >= t) ?? hints.exits[0] ?? null;
}

export class Hints {
  /** `redraw`: the workspace's renderers (timeline and info show the hints). */
  constructor({ store, api, redraw }) {
    Object.assign(this, { store, api, redraw });
    this.current = null; // the hints, with the key of the track they are of
    this.of = null; // "id:revision" the hints are (being) fetched for
    store.on('docs', (_, kind) => { if (kind === 'track') this.refresh(); });
    store.on('selection', (_, kind) => { if (kind === 'track') this.refresh(); });
  }

  /** Ask for the selected track's hints when its saved revision is not the one they are of. */
  refresh() {
    const tr = this.store.selected('track');
    const want = tr?.id != null && tr.save === 'saved' ? `${tr.id}:${tr.revision}` : null;
    if (want === this.of) return;
    this.of = want;
    this.current = null;
    if (!want) { this.redraw.timeline(); return; }
    this.api.hints(tr.id).then((hints) => {
      if (this.of !== want) return; // another revision or track meanwhile
      this.current = { ...hints, key: tr.key };
      this.redraw.timeline();
      this.redraw.info();
    }).catch(() => {});
  }

  /** Jump to where the hints point: the frame to check next, or the proposed EXIT. */
  jump(which) {
    const { store } = this;
    const hints = this.current;
    if (!hints || hints.key !== store.state.selected.track) {
      store.notify(hints?.note ?? 'No hints yet: they come once the track is saved');
      return;
    }
    const target = hintTarget(hints, which, store.state.t);
    if (target === null) {
      store.notify(which === 'next' ? 'The flow agrees with this track on every frame'
        : 'No EXIT is proposed on this track');
    } else {
      store.seek(target);
    }
  }
}
