// The TAP-Net suggestions panel: a view over `state.suggestions` (the machine-made
// suggestions of the open video, listed apart from the tracks). Events: prelabel (ask the
// model for pre-labels), accept (suggestion). In a review nothing here may be asked for or
// accepted. The controller is workspace/suggestions.js. Text only through text nodes.

import { clear, h } from '../lib/dom.js';

export class SuggestionsView {
  /** The panel goes at the end of `anchor` (the left side panel, under the tracks). */
  constructor(anchor) {
    this.root = h('section', { class: 'suggestions', dataset: { testid: 'suggestions' } });
    anchor.append(this.root);
    this.handlers = {};
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render({ suggestions: { items, status, accepting }, review }) {
    const readOnly = Boolean(review); // a review changes one track, nothing else
    clear(this.root);
    this.root.append(h('h3', {}, `Suggestions (${items.length})`),
      h('button', { type: 'button', dataset: { testid: 'prelabel' },
        title: 'TAP-Net pre-labels for M points inside each object\u2019s boxes',
        disabled: readOnly, onclick: () => this.handlers.prelabel?.() },
      'Pre-label with TAP-Net'));
    if (status) this.root.append(h('p', { class: 'legend' }, status));
    const list = h('ul', { class: 'plain' });
    for (const s of items) {
      const seen = s.occluded.filter((o) => !o).length;
      list.append(h('li', { dataset: { testid: 'suggestion' } },
        h('span', {}, `#${s.id} from t=${s.query.t}`),
        h('span', {}, ` visible on ${seen} of ${s.occluded.length} frames`),
        h('span', { class: 'legend', title: s.checkpoint_sha256 ?? '' }, ` ${s.model}`),
        h('button', { type: 'button', dataset: { testid: 'accept-suggestion' },
          disabled: readOnly || accepting !== null, onclick: () => this.handlers.accept?.(s) },
        accepting === s.id ? 'Accepting…' : 'Accept')));
    }
    this.root.append(list);
  }
}
