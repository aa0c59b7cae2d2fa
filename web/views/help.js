// The `?` overlay, built from the shortcut table.

import { clear, h } from '../lib/dom.js';
import { keyLabel, SHORTCUTS } from '../lib/shortcuts.js';

export class HelpView {
  constructor(root) {
    this.root = root;
    this.body = root.querySelector('#help-body');
    this.handlers = {};
    root.querySelector('#help-close').addEventListener('click', () => this.handlers.close?.());
    root.addEventListener('click', (e) => { if (e.target === root) this.handlers.close?.(); });
    const groups = [...new Set(SHORTCUTS.map((s) => s.group))];
    const row = (s) => h('div', {}, h('span', {}, s.help),
      h('span', {}, ...s.keys.map((k) => h('kbd', {}, keyLabel(k)))));
    const section = (g) => h('section', {}, h('h3', {}, g),
      ...SHORTCUTS.filter((s) => s.group === g).map(row));
    clear(this.body).append(...groups.map(section));
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render(open) { this.root.hidden = !open; }
}
