// Information panel: video, current frame, and the selected track's keyframes.
// Events: seek t, delete t.

import { clear, h } from '../lib/dom.js';
import { percent } from '../lib/format.js';

export class InfoView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render({ video, t, track, readOnly, hints = null }) {
    clear(this.root);
    if (!video) return;
    const p = track?.points?.[t];
    const rows = [
      ['video', video.name], ['size', `${video.width} × ${video.height}`],
      ['frames', `${video.n_frames} @ ${fps(video.fps)} fps`
        + (video.stated_fps ? ` (by its timestamps; the file says ${fps(video.stated_fps)})` : '')],
      ['flow', video.flow_status === 'running'
        ? `running ${percent(video.flow_progress)}` : video.flow_status],
      ['frame', `${t} / ${video.n_frames - 1}`],
    ];
    if (track) {
      rows.push(['point', p ? `${p[0].toFixed(1)}, ${p[1].toFixed(1)}` : 'occluded']);
      rows.push(['method', track.method ?? track.interpolation]);
      if (track.note) rows.push(['note', track.note]);
      if (track.error) rows.push(['status', track.error]);
      if (hints?.next_click != null) {
        rows.push(['check next', `frame ${hints.next_click}: the flow doubts it most `
          + `(${hints.doubt[hints.next_click]} px; w jumps there)`]);
      }
      if (hints?.exits.length) {
        rows.push(['EXIT?', `probably out of view after frame ${hints.exits.join(', ')} `
          + '(Shift+W jumps there)']);
      }
    }
    const dl = h('dl', {}, ...rows.flatMap(([k, v]) => [h('dt', {}, k), h('dd', {}, v)]));
    this.root.append(h('div', { class: 'info' }, h('h3', {}, 'Information'), dl));
    if (!track) return;
    this.root.append(h('h3', {}, `Keyframes (${track.keyframes.length})`));
    const list = h('ul', { class: 'plain kf-list' });
    for (const kf of track.keyframes) {
      const del = readOnly ? '' : h('button', { type: 'button', title: 'delete',
        onclick: (e) => { e.stopPropagation(); this.handlers.delete?.(kf.t); } }, '×');
      const li = h('li', { class: kf.t === t ? 'current' : '' }, h('span', {}, String(kf.t)),
        h('span', { class: `kind-${kf.kind}` }, kf.kind),
        h('span', {}, `${kf.x.toFixed(1)}, ${kf.y.toFixed(1)}`), del);
      li.addEventListener('click', () => this.handlers.seek?.(kf.t));
      list.append(li);
    }
    this.root.append(list, h('p', { class: 'legend' },
      '▲ ENTER  ■ MOVE  ✕ EXIT · solid ring: keyframe on this frame, dashed: assisted'));
  }
}

/** A frame rate for people: 2.3, 25, 29.97. */
function fps(value) {
  return value === null || value === undefined ? '?' : String(Math.round(value * 100) / 100);
}
