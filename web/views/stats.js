// The lead's dataset statistics on the dashboard (GET /api/projects/P/stats and its PNG):
// on request (event show, 'accepted' | 'all'), a table of the distributions the paper
// reports and the histograms as an image. Text goes in as text nodes only.

import { clear, h } from '../lib/dom.js';
import { orDash, plural } from '../lib/format.js';

const ROWS = [
  ['points_per_video', 'points per video', (v) => v.toFixed(1)],
  ['diameter', 'trajectory diameter (fraction of the image)', (v) => v.toFixed(3)],
  ['segments', 'visible segments per track', (v) => v.toFixed(2)],
  ['occluded_fraction', 'occluded fraction per track', (v) => v.toFixed(3)],
  ['clusters_per_video', 'trajectory clusters per video', (v) => v.toFixed(1)],
];

export class StatsView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.image = null;
    const button = (tracks, text) => h('button', { type: 'button',
      dataset: { testid: `stats-${tracks}` }, onclick: () => this.handlers.show?.(tracks) }, text);
    this.body = h('div', { dataset: { testid: 'stats' } });
    root.append(h('h3', {}, 'Dataset statistics'), h('p', { class: 'row' }, 'Of the tracks an '
      + 'export would write: ', button('accepted', 'accepted tracks'), ' ',
    button('all', 'all tracks')), this.body);
  }

  bind(event, handler) { this.handlers[event] = handler; }

  /** `stats` from the API, `plot` a Blob (PNG) or null. */
  render(stats, plot) {
    if (this.image) URL.revokeObjectURL(this.image);
    this.image = plot ? URL.createObjectURL(plot) : null;
    const head = ['', 'count', 'mean', 'median', 'min', 'max'].map((x) => h('th', {}, x));
    const rows = ROWS.map(([key, label, f]) => {
      const d = stats[key];
      return h('tr', {}, h('td', {}, label), h('td', {}, String(d.count)),
        ...[d.mean, d.median, d.min, d.max].map((v) => h('td', {}, orDash(v, f))));
    });
    clear(this.body).append(
      h('p', { class: 'muted' }, `${stats.tracks} tracks: ${plural(stats.videos, 'video')}, `
        + `${plural(stats.points, 'point')}${stats.skipped.length
          ? `, ${plural(stats.skipped.length, 'video')} left out` : ''}`),
      ...(stats.note ? [h('p', { class: 'muted' }, stats.note)] : []),
      h('table', { class: 'dash', dataset: { testid: 'stats-table' } }, h('thead', {},
        h('tr', {}, ...head)), h('tbody', {}, ...rows)),
      ...(this.image ? [h('img', { src: this.image, class: 'stats-plot',
        alt: 'histograms of the statistics', dataset: { testid: 'stats-plot' } })] : []));
  }
}
