// The lead's dashboard page's controller: opens a project's dashboard, fills its sections
// (figures and agreement, exports, imports, statistics, tasks, settings and team), turns
// their events into API calls, and polls exports while one runs. Errors go to a toast.

import { discardIfAsked, errorText } from './api.js';
import { poll } from './lib/poll.js';
import { jobRunning } from './lib/status.js';
import { DashboardView } from './views/dashboard.js';
import { ExportsView } from './views/exports.js';
import { ImportsView } from './views/imports.js';
import { SettingsView } from './views/settings.js';
import { StatsView } from './views/stats.js';
import { TasksView } from './views/tasks.js';

const EXPORT_POLL_MS = 1000;
const IMPORT_POLL_MS = 1000;

/** Let the browser save `url` as `name` (straight to disk: no copy in the page's memory). */
function save(url, name) {
  const link = document.createElement('a');
  link.href = url;
  link.download = name;
  document.body.append(link);
  link.click();
  link.remove();
}

/** Fetch a small file with the bearer token (`fetchBlob`) and save it as `name`. */
async function download(fetchBlob, name) {
  const url = URL.createObjectURL(await fetchBlob());
  save(url, name);
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

export class DashboardPage {
  constructor({ store, api, chrome, $ }) {
    Object.assign(this, { store, api, chrome });
    this.pid = null;
    this.exportPoll = null;
    this.views = {
      dashboard: new DashboardView($('#dashboard-view')),
      exports: new ExportsView($('#dashboard-exports')),
      imports: new ImportsView($('#dashboard-imports')),
      stats: new StatsView($('#dashboard-stats')),
      tasks: new TasksView($('#dashboard-tasks')),
      settings: new SettingsView($('#dashboard-settings')),
    };
    this.bindViews();
  }

  show(visible) { this.views.dashboard.show(visible); }

  /** Run `action`; a refusal or a network error becomes a toast. */
  async attempt(action) {
    try {
      await action();
    } catch (err) {
      this.chrome.toast(errorText(err));
    }
  }

  async open({ pid }) {
    this.pid = pid;
    const { api, views } = this;
    const [project, data, agreement, members, users, tasks] = await Promise.all([
      api.project(pid), api.dashboard(pid), api.agreement(pid).catch(() => null),
      api.members(pid), this.everyUser(), api.tasks(pid)]);
    views.dashboard.render(project, data, agreement);
    views.settings.render(project);
    views.settings.renderMembers(members);
    views.settings.renderUsers(users);
    views.tasks.render(tasks, assignable(members),
      new Map(data.videos.map((v) => [v.video_id, v.name])));
    this.chrome.renderCrumbs([['Projects', '#/projects'], [project.name, `#/projects/${pid}`],
      ['Dashboard', null]]);
    await this.refreshExports();
  }

  /** Still on this project's dashboard? (Polls and late answers stop when not.) */
  current(pid) {
    const { route } = this.store.state;
    return route.name === 'dashboard' && route.params.pid === pid && this.pid === pid;
  }

  /** Show the project's exports, and poll them while one is queued or running. */
  async refreshExports() {
    const { pid } = this;
    this.exportPoll?.cancel();
    if (!this.current(pid) || !await this.showExports(pid)) return;
    this.exportPoll = poll(() => this.showExports(pid), { every: EXPORT_POLL_MS, giveUpAfter: 1 });
    this.exportPoll.done.catch((err) => this.chrome.toast(errorText(err)));
  }

  /** Render the exports of `pid`; true while one is queued or running there. */
  async showExports(pid) {
    if (!this.current(pid)) return false;
    const list = await this.api.exports(pid);
    this.views.exports.render(list);
    return list.some((e) => jobRunning(e.status));
  }

  /** Every user, for an account with the lead role (the team table); else null. */
  everyUser() {
    return this.store.state.session.user.role === 'lead' ? this.api.users() : Promise.resolve(null);
  }

  async refreshUsers() {
    const { settings, tasks } = this.views;
    const [members, users] = await Promise.all([this.api.members(this.pid), this.everyUser()]);
    settings.renderMembers(members);
    settings.renderUsers(users);
    tasks.render(tasks.tasks, assignable(members), tasks.videoNames);
  }

  async refreshTasks() {
    const { tasks } = this.views;
    tasks.render(await this.api.tasks(this.pid), tasks.users, tasks.videoNames);
  }

  bindViews() {
    const { api, store, views } = this;
    views.dashboard.bind('csv', (table) => this.attempt(() => download(
      () => api.dashboardCsv(this.pid, table), `project-${this.pid}-${table}.csv`)));
    views.dashboard.bind('unmark', (video) => this.attempt(async () => {
      if (!window.confirm(`Unmark ${video.name} for double annotation?`)) return;
      // The second annotation holds work (or is complete): delete it only when asked.
      await discardIfAsked((discard) => api.unmarkDouble(video.video_id, discard),
        (detail) => window.confirm(`${detail}\n\nDelete it?`));
      store.notify(`${video.name} is no longer marked for double annotation`);
      await this.open({ pid: this.pid });
    }));

    views.exports.bind('create', (body) => this.attempt(async () => {
      const made = await api.createExport(this.pid, body);
      store.notify(`Export ${made.id} queued: ${made.format}, ${made.resolution}, `
        + `${made.tracks} tracks`);
      await this.refreshExports();
    }));
    // An export may be gigabytes: a short-lived link the browser follows, not a Blob.
    views.exports.bind('download', (e) => this.attempt(async () => {
      save((await api.exportLink(e.id)).url, e.filename);
    }));
    views.exports.bind('remove', (e) => this.attempt(async () => {
      if (!window.confirm(`Delete export ${e.id} and its file from the server?`)) return;
      await api.deleteExport(e.id);
      await this.refreshExports();
    }));

    views.imports.bind('import', (request) => this.importDataset(request));

    views.stats.bind('show', (tracks) => this.attempt(async () => {
      const stats = await api.stats(this.pid, tracks);
      views.stats.render(stats, stats.points ? await api.statsPlot(this.pid, tracks) : null);
    }));

    views.tasks.bind('assign', async (task, userId) => {
      await this.attempt(async () => {
        const given = await api.assignTask(task.id, userId);
        store.notify(userId === null ? `Task ${task.id} is back in the queue`
          : `Task ${task.id} given to ${given.assignee}`);
      });
      await this.attempt(() => this.refreshTasks()); // after a refusal too: undo the choice
    });

    views.settings.bind('save', (changes) => this.attempt(async () => {
      views.settings.render(await api.updateProject(this.pid, changes));
      store.notify(`Settings saved: ${Object.keys(changes).join(', ')}`);
      if (changes.name) await this.open({ pid: this.pid }); // the heading and the crumbs name it
    }));
    views.settings.bind('addUser', (body) => this.attempt(async () => {
      const user = await api.createUser(body);
      views.settings.clearUserForm();
      await this.refreshUsers();
      store.notify(`User ${user.username} added as ${user.role}`);
    }));
    views.settings.bind('addMember', (body) => this.attempt(async () => {
      const member = await api.addMember(this.pid, body);
      views.settings.clearMemberForm();
      await this.refreshUsers();
      store.notify(`${member.username} is a member, as ${member.role}`);
    }));
    views.settings.bind('updateMember', async (member, role) => {
      await this.attempt(async () => {
        await api.updateMember(this.pid, member.user_id, { role });
        store.notify(`${member.username} is ${role} in this project`);
      });
      await this.attempt(async () => { await this.refreshUsers(); await this.refreshTasks(); });
    });
    views.settings.bind('removeMember', async (member) => {
      if (!window.confirm(`Take ${member.username} out of this project? Their work stays.`)) return;
      await this.attempt(async () => {
        await api.removeMember(this.pid, member.user_id);
        store.notify(`${member.username} is no longer a member`);
      });
      await this.attempt(async () => { await this.refreshUsers(); await this.refreshTasks(); });
    });
    views.settings.bind('updateUser', async (user, change) => {
      await this.attempt(async () => {
        const changed = await api.updateUser(user.id, change);
        const what = change.password ? 'has a new password (signed out everywhere)'
          : `is ${changed.role}, ${changed.active ? 'active' : 'inactive (signed out)'}`;
        store.notify(`${changed.username} ${what}`);
      });
      // After a refusal too (the controls show the stored values again); a deactivation or
      // a role change may have freed tasks.
      await this.attempt(async () => { await this.refreshUsers(); await this.refreshTasks(); });
    });
  }

  /** Upload a dataset file, then follow its import job to the end. */
  async importDataset({ file, format, trackState }) {
    const { api, views } = this;
    const status = { name: file.name, phase: 'upload', fraction: 0, status: 'running' };
    const show = (change) => views.imports.renderStatus(Object.assign(status, change));
    show({});
    try {
      let job = await api.uploadImport(this.pid, file, { format, trackState },
        (fraction) => show({ fraction }));
      const running = () => jobRunning(job.status);
      if (running()) {
        show({ phase: 'import', fraction: job.progress });
        await poll(async () => {
          job = await api.importJob(job.id);
          if (running()) show({ phase: 'import', fraction: job.progress });
          return running();
        }, { every: IMPORT_POLL_MS, giveUpAfter: 1 }).done;
      }
      show({ fraction: 1, status: job.status, error: job.error, summary: job.summary });
      if (job.status === 'done') views.imports.reset();
    } catch (err) {
      show({ status: 'failed', error: errorText(err) });
    }
  }
}

/** Members as the task board's people to give a task to (their role in this project). */
function assignable(members) {
  return members.map((m) => ({ id: m.user_id, username: m.username, role: m.role,
    active: m.active }));
}
