// The lead's dashboard: progress per stage and video, active time per user, accounting
// figures (GET /api/projects/P/dashboard). Text goes in as text nodes only.

import { clear, h } from '../lib/dom.js';

const minutes = (s) => `${(s / 60).toFixed(1)} min`;
const num = (v) => (v === null || v === undefined ? '–' : String(v));
const done = (c) => `${c.done} / ${c.total}`;

function table(headers, rows) {
  const head = h('tr', {}, ...headers.map((x) => h('th', {}, x)));
  return h('table', { class: 'dash' }, h('thead', {}, head),
    h('tbody', {}, ...rows.map((r) => h('tr', {}, ...r.map((x) => h('td', {}, x))))));
}

export class DashboardView {
  constructor(root) {
    this.root = root;
    this.body = root.querySelector('#dashboard-body');
    this.heading = root.querySelector('#dashboard-heading');
  }

  show(visible) { this.root.hidden = !visible; }

  render(project, data) {
    this.heading.textContent = `Dashboard of ${project.name}`;
    const { progress: p, totals: t } = data;
    clear(this.body).append(
      h('p', { class: 'muted' }, `objects ${done(p.objects)} · points ${done(p.points)} · `
        + `reviews ${done(p.review)} · tracks: ${p.tracks.draft} draft, ${p.tracks.in_review} in `
        + `review, ${p.tracks.accepted} accepted`),
      h('p', { class: 'muted' }, `active ${minutes(t.active_seconds)} · ${t.segments} segments, `
        + `${num(t.clicks_per_segment)} clicks and ${num(t.frames_per_segment)} frames per segment · `
        + `${num(t.rounds_per_track)} rounds per track · ${num(t.annotators_per_video)} annotators `
        + 'per video'),
      h('h3', {}, 'Videos'),
      table(['video', 'stage', 'objects', 'points', 'reviews', 'accepted', 'annotators', 'active',
        'clicks/seg', 'frames/seg', 'rounds/track'], data.videos.map((v) => [v.name, v.stage,
        done(v.tasks.objects), done(v.tasks.points), done(v.tasks.review),
        `${v.tracks.accepted} / ${v.tracks.draft + v.tracks.in_review + v.tracks.accepted}`,
        num(v.annotators), minutes(v.active_seconds), num(v.clicks_per_segment),
        num(v.frames_per_segment), num(v.rounds_per_track)])),
      h('h3', {}, 'People'),
      table(['user', 'objects', 'points', 'review', 'total'], data.users.map((u) => [u.username,
        minutes(u.by_stage.objects), minutes(u.by_stage.points), minutes(u.by_stage.review),
        minutes(u.active_seconds)])),
      h('p', { class: 'muted' }, 'CSV: GET /api/projects/'
        + `${project.id}/dashboard.csv (a row per video; ?table=time per user, task and stage)`));
  }
}
