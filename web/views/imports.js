// The lead's dataset import on the dashboard: a TAP-Vid file (a pickle, or a zip of
// tapvid-kinetics shards), its format and the state its tracks get (event import, {file,
// format, trackState}); then the upload's and the import job's progress (renderStatus).
// Pickles run code when read: the server takes them from leads only. Text nodes only.

import { clear, h, labelledSelect, progressBar } from '../lib/dom.js';
import { plural } from '../lib/format.js';
import { FORMATS } from './exports.js';

export class ImportsView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.form = h('form', { class: 'inline-form', dataset: { testid: 'import-form' } },
      labelledSelect('format', 'format', FORMATS.map((f) => [f, f]), 'import-format'),
      labelledSelect('tracks become', 'trackState',
        [['accepted', 'accepted'], ['draft', 'drafts (to review)']], 'import-state'),
      h('input', { type: 'file', name: 'file', accept: '.pkl,.pickle,.zip', required: true,
        dataset: { testid: 'import-file' } }),
      h('button', { type: 'submit', dataset: { testid: 'import-start' } }, 'Import'));
    this.form.addEventListener('submit', (e) => {
      e.preventDefault();
      const f = this.form.elements;
      const [file] = f.file.files;
      if (file) {
        this.handlers.import?.({ file, format: f.format.value, trackState: f.trackState.value });
      }
    });
    this.status = h('div', { dataset: { testid: 'import-status' } });
    root.append(h('h3', {}, 'Import a TAP-Vid dataset'), this.form, this.status,
      h('p', { class: 'muted' }, 'Each video of the dataset becomes a video of this project, '
        + 'its tracks imported as given. The file is read without running anything in it: '
        + 'a pickle that names anything but arrays, lists and numbers is refused.'));
  }

  bind(event, handler) { this.handlers[event] = handler; }

  reset() { this.form.reset(); }

  /** `{name, phase: 'upload'|'import', fraction, status, error, summary}` or null. */
  renderStatus(s) {
    clear(this.status);
    if (!s) return;
    const text = s.status === 'failed' ? `${s.name}: ${s.error}`
      : s.status === 'done' ? `${s.name}: ${plural(s.summary.videos.length, 'video')}, `
        + `${plural(s.summary.tracks, 'track')} imported`
        : `${s.phase} ${s.name}`;
    this.status.append(h('div', { dataset: { testid: 'import', status: s.status } },
      progressBar(text, s.fraction, s.status, s.error)));
  }
}
