// The lead's dashboard: progress per stage and video, active time per user, task, video and
// stage, accounting figures (GET /api/projects/P/dashboard), CSV downloads of its tables
// (event csv with the table's name) and the agreement report, whose rows unmark a video
// (event unmark, report row). Text goes in as text nodes only.

import { clear, h } from '../lib/dom.js';
import { orDash, percent } from '../lib/format.js';

const minutes = (s) => `${(s / 60).toFixed(1)} min`;
const done = (c) => `${c.done} / ${c.total}`;

function table(headers, rows, testid = undefined) {
  const head = h('tr', {}, ...headers.map((x) => h('th', {}, x)));
  return h('table', { class: 'dash', dataset: testid ? { testid } : {} }, h('thead', {}, head),
    h('tbody', {}, ...rows.map((r) => h('tr', {}, ...r.map((x) => h('td', {}, x))))));
}

const pct = (v) => orDash(v, (f) => percent(f, 1));
const AGREEMENT = ['occlusion_accuracy', 'pts_within_1', 'pts_within_2', 'pts_within_4',
  'pts_within_8', 'pts_within_16', 'average_pts_within_thresh'];

/** The inter-rater table (GET /api/projects/P/agreement): a row per double-annotated video,
 * with a button that unmarks it (`unmark(video)`), and the pooled mean. */
function agreementSection(report, unmark) {
  if (!report?.videos.length) return [];
  const cells = (m) => AGREEMENT.map((k) => pct(m?.[k]));
  const rows = report.videos.map((v) => [v.name, v.status, orDash(v.second_annotator),
    String(v.queries), ...cells(v.metrics), h('button', { type: 'button', class: 'link',
      dataset: { testid: 'unmark-double' }, title: 'Undo the mark: the double task and its '
        + 'tracks go; you are asked before work is deleted', onclick: () => unmark(v) },
    'unmark')]);
  if (report.pooled) {
    rows.push([`pooled (${report.pooled_videos} videos)`, '', '', '', ...cells(report.pooled),
      '']);
  }
  return [h('h3', {}, 'Inter-rater agreement (double annotation)'),
    h('div', { dataset: { testid: 'agreement' } }, table(['video', 'status', 'second annotator',
      'points', 'OA', '<δ1', '<δ2', '<δ4', '<δ8', '<δ16', '<δavg', ''], rows)),
    h('p', { class: 'muted' }, report.note)];
}

export class DashboardView {
  constructor(root) {
    this.root = root;
    this.body = root.querySelector('#dashboard-body');
    this.heading = root.querySelector('#dashboard-heading');
    this.handlers = {};
    for (const b of root.querySelectorAll('#dashboard-csv button')) {
      b.addEventListener('click', () => this.handlers.csv?.(b.dataset.table));
    }
  }

  bind(event, handler) { this.handlers[event] = handler; }

  show(visible) { this.root.hidden = !visible; }

  render(project, data, agreement = null) {
    this.heading.textContent = `Dashboard of ${project.name}`;
    const { progress: p, totals: t } = data;
    const names = new Map(data.videos.map((v) => [v.video_id, v.name]));
    clear(this.body).append(
      h('p', { class: 'muted' }, `objects ${done(p.objects)} · points ${done(p.points)} · `
        + `reviews ${done(p.review)} · tracks: ${p.tracks.draft} draft, ${p.tracks.in_review} in `
        + `review, ${p.tracks.accepted} accepted`),
      h('p', { class: 'muted' }, `active ${minutes(t.active_seconds)} · ${t.segments} segments, `
        + `${orDash(t.clicks_per_segment)} clicks and ${orDash(t.frames_per_segment)} frames `
        + `per segment · ${orDash(t.rounds_per_track)} rounds per track · `
        + `${orDash(t.annotators_per_video)} annotators per video`),
      ...(p.double?.total ? [h('p', { class: 'muted' }, `double annotation ${done(p.double)}`)]
        : []),
      h('h3', {}, 'Videos'),
      table(['video', 'stage', 'objects', 'points', 'reviews', 'accepted', 'annotators', 'active',
        'clicks/seg', 'frames/seg', 'rounds/track'], data.videos.map((v) => [v.name, v.stage,
        done(v.tasks.objects), done(v.tasks.points), done(v.tasks.review),
        `${v.tracks.accepted} / ${v.tracks.draft + v.tracks.in_review + v.tracks.accepted}`,
        orDash(v.annotators), minutes(v.active_seconds), orDash(v.clicks_per_segment),
        orDash(v.frames_per_segment), orDash(v.rounds_per_track)]), 'dash-videos'),
      h('h3', {}, 'People'),
      table(['user', 'objects', 'points', 'review', 'double', 'total', 'tasks done',
        'tracks made', 'revisions saved', 'reviews'], data.users.map((u) => [u.username,
        minutes(u.by_stage.objects), minutes(u.by_stage.points), minutes(u.by_stage.review),
        minutes(u.by_stage.double ?? 0), minutes(u.active_seconds), orDash(u.tasks_done),
        orDash(u.tracks_created), orDash(u.revisions_saved), orDash(u.reviews)]), 'dash-people'),
      h('h3', {}, 'Active time per user, task, video and stage'),
      table(['user', 'task', 'video', 'stage', 'active'], data.time.map((r) => [r.username,
        orDash(r.task_id), names.get(r.video_id) ?? String(r.video_id),
        r.stage, minutes(r.active_seconds)])),
      ...agreementSection(agreement, (v) => this.handlers.unmark?.(v)));
  }
}
