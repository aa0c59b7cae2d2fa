// The lead's task board on the dashboard: every task of the project that is not done (or
// all of them), with its state, why a waiting task waits, its holder and lease, and a choice
// per task that gives it to a user or back to the queue (event assign, task, user id or
// null). Text goes in as text nodes only.

import { clear, h } from '../lib/dom.js';
import { dateTime, orDash } from '../lib/format.js';

const QUEUE = '';

function what(task) {
  if (task.kind === 'review') return `track ${task.track_id}, round ${task.round}`;
  if (task.object_id !== null) return `object ${task.object_id}`;
  return '';
}

export class TasksView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.all = h('input', { type: 'checkbox', dataset: { testid: 'tasks-all' } });
    this.all.addEventListener('change', () => this.draw());
    this.body = h('div', { dataset: { testid: 'tasks' } });
    root.append(h('h3', {}, 'Tasks'), h('label', { class: 'muted' }, this.all,
      ' show done tasks too'), this.body);
    this.tasks = [];
    this.users = [];
    this.videoNames = new Map();
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render(tasks, users, videoNames) {
    Object.assign(this, { tasks, users, videoNames });
    this.draw();
  }

  draw() {
    const shown = this.all.checked ? this.tasks : this.tasks.filter((t) => t.state !== 'done');
    clear(this.body);
    if (!shown.length) {
      this.body.append(h('p', { class: 'muted' }, this.tasks.length ? 'Every task is done.'
        : 'No tasks yet: they appear as videos become ready.'));
      return;
    }
    const head = ['id', 'kind', 'video', 'of', 'state', 'holder', 'lease until', 'give to']
      .map((x) => h('th', {}, x));
    const rows = shown.map((t) => {
      const state = t.reason ? h('span', { title: t.reason }, `${t.state}: ${t.reason}`) : t.state;
      const choice = h('select', { dataset: { testid: 'task-assign' }, disabled: t.state === 'done',
        title: 'Give the task to a user (a fresh lease), or back to the queue' },
      h('option', { value: QUEUE }, '(queue)'),
      ...this.users.map((u) => h('option', { value: String(u.id),
        disabled: !u.active || t.excluded.includes(u.id) }, `${u.username} (${u.role})`)));
      choice.value = t.state === 'claimed' && t.assignee_id !== null ? String(t.assignee_id)
        : QUEUE;
      choice.addEventListener('change', () => this.handlers.assign?.(t,
        choice.value === QUEUE ? null : Number(choice.value)));
      return h('tr', { dataset: { testid: 'task-row', task: String(t.id), state: t.state } },
        h('td', {}, String(t.id)), h('td', {}, t.kind),
        h('td', {}, this.videoNames.get(t.video_id) ?? String(t.video_id)), h('td', {}, what(t)),
        h('td', {}, state), h('td', {}, orDash(t.assignee)), h('td', {}, dateTime(t.lease_expires_at)),
        h('td', {}, choice));
    });
    this.body.append(h('table', { class: 'dash' }, h('thead', {}, h('tr', {}, ...head)),
      h('tbody', {}, ...rows)));
  }
}
