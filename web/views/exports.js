// The lead's exports on the dashboard: a form that queues a TAP-Vid export (format,
// resolution, which tracks), and the project's exports with their progress, size and
// summary, a download button (event download, export) and a delete button (event remove,
// export). Text goes in as text nodes only.

import { clear, h, labelledSelect, progressBar } from '../lib/dom.js';
import { dateTime, orDash, plural } from '../lib/format.js';
import { jobRunning } from '../lib/status.js';

/** The TAP-Vid dataset formats the server writes and reads. */
export const FORMATS = ['tapvid-davis', 'tapvid-kinetics', 'tapvid-rgb-stacking'];

const size = (bytes) => orDash(bytes, (b) => {
  const mib = b / 2 ** 20;
  return mib >= 1024 ? `${(mib / 1024).toFixed(2)} GiB` : `${mib.toFixed(1)} MiB`;
});

const select = (name, options, label) => labelledSelect(label, name, options, `export-${name}`);

/** What an export holds, for a person: "3 videos, 12 tracks" or the note of an empty one. */
function contents(e) {
  if (!e.summary) return e.error ?? '';
  const { videos, tracks, note } = e.summary;
  return note ?? `${plural(videos, 'video')}, ${plural(tracks, 'track')}`;
}

export class ExportsView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.form = h('form', { class: 'row', dataset: { testid: 'export-form' } },
      select('format', FORMATS.map((f) => [f, f]), 'format'),
      select('resolution', [['256', '256×256'], ['native', 'native']], 'frames'),
      select('tracks', [['accepted', 'accepted tracks'], ['all', 'all tracks']], 'tracks'),
      h('button', { type: 'submit', dataset: { testid: 'export-start' } }, 'Export'));
    this.form.addEventListener('submit', (e) => {
      e.preventDefault();
      const f = this.form.elements;
      const resolution = f.resolution.value === 'native' ? 'native' : 256;
      this.handlers.create?.({ format: f.format.value, resolution, tracks: f.tracks.value });
    });
    this.list = h('div', { dataset: { testid: 'export-list' } });
    root.append(h('h3', {}, 'Exports'), this.form, this.list,
      h('p', { class: 'muted' }, 'Only the newest exports keep their files on the server '
        + '(TAPVID_EXPORTS_KEEP); export again for an older one.'));
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render(exports) {
    clear(this.list);
    if (!exports.length) {
      this.list.append(h('p', { class: 'muted' }, 'No exports yet.'));
      return;
    }
    const head = ['id', 'created', 'format', 'frames', 'tracks', 'status', 'contents', 'size', '']
      .map((x) => h('th', {}, x));
    const rows = exports.map((e) => {
      const removed = e.removed_at !== null;
      const actions = h('td', {});
      if (e.download) {
        actions.append(h('button', { type: 'button', dataset: { testid: 'export-download' },
          onclick: () => this.handlers.download?.(e) }, 'Download'));
      }
      if (!jobRunning(e.status)) { // done or failed
        actions.append(h('button', { type: 'button', class: 'link',
          dataset: { testid: 'export-delete' }, onclick: () => this.handlers.remove?.(e) },
        'delete'));
      }
      const status = removed ? h('span', { class: 'muted', title: e.removed_at },
        'file removed') : progressBar(e.status, e.progress, e.status, e.error);
      return h('tr', { dataset: { testid: 'export-row', status: e.status } },
        h('td', {}, String(e.id)), h('td', {}, dateTime(e.created_at)),
        h('td', {}, e.format), h('td', {}, String(e.resolution)), h('td', {}, e.tracks),
        h('td', {}, status), h('td', {}, contents(e)), h('td', {}, size(e.summary?.bytes)),
        actions);
    });
    this.list.append(h('table', { class: 'dash' }, h('thead', {}, h('tr', {}, ...head)),
      h('tbody', {}, ...rows)));
  }
}
