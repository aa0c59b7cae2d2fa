// Composition root: builds the store, the API client, the saver and the views, wires them,
// and routes by the URL hash (#/login, #/projects[/ID], #/projects/ID/dashboard (the lead's
// page, dashboard-page.js), #/videos/ID[/review/TRACK]).

import { Api } from './api.js';
import { DashboardPage } from './dashboard-page.js';
import { $ } from './lib/dom.js';
import { poll } from './lib/poll.js';
import { actionFor } from './lib/shortcuts.js';
import { Store } from './store.js';
import { Sync } from './sync.js';
import { ChromeView } from './views/chrome.js';
import { DocListView } from './views/doc-list.js';
import { FrameView } from './views/frame-view.js';
import { HelpView } from './views/help.js';
import { InfoView } from './views/info.js';
import { LoginView } from './views/login.js';
import { PlayerView } from './views/player.js';
import { ProjectsView } from './views/projects.js';
import { SuggestionsView } from './views/suggestions.js';
import { TimelineView } from './views/timeline.js';
import { Workspace } from './workspace.js';
import { Suggestions } from './workspace/suggestions.js';

const store = new Store({ storage: window.localStorage });
const api = new Api({ token: store.state.session?.token ?? null });
const sync = new Sync({ store, api });
const chrome = new ChromeView(document);
const login = new LoginView($('#login-view'));
const projects = new ProjectsView($('#projects-view'));
const help = new HelpView($('#help-overlay'));
const dashboard = new DashboardPage({ store, api, chrome, $ });
const annotateRoot = $('#annotate-view');
const suggestionsView = new SuggestionsView($('.side.left'));
const suggestions = new Suggestions({ store, api }); // TAP-Net pre-labels
const workspace = new Workspace({
  store, api, sync, suggestions,
  views: {
    chrome,
    frame: new FrameView({ canvas: $('#frame-canvas'), stage: $('#stage'), loupe: $('#loupe'),
      hud: $('#hud') }),
    player: new PlayerView($('#player').parentElement),
    list: new DocListView({ list: $('#doc-list'), heading: $('#list-heading') }),
    timeline: new TimelineView($('#timelines')),
    info: new InfoView($('#info')),
  },
});

// --- session ------------------------------------------------------------------------------
api.onUnauthorized = () => {
  store.setSession(null);
  location.hash = '#/login';
};
login.bind('submit', async ({ username, password }) => {
  login.render({ busy: true });
  try {
    const out = await api.login(username, password);
    api.token = out.token;
    store.setSession({ token: out.token, user: out.user, expires_at: out.expires_at });
    login.render({});
    location.hash = store.state.afterLogin ?? '#/projects';
  } catch (err) {
    login.render({ error: err.detail ?? String(err) });
  }
});
chrome.bind('logout', async () => {
  await sync.flushAll();
  await api.logout().catch(() => {});
  api.token = null;
  store.setSession(null);
  location.hash = '#/login';
});
store.on('session', (s) => chrome.renderSession(s.session));
store.on('save', () => chrome.renderSave(store.saveSummary()));
store.on('notice', (s) => chrome.toast(s.notice));
store.on('help', (s) => help.render(s.help));
store.on('history', () => chrome.renderHistory(store.history));
store.on('review', (s) => chrome.renderReview(s.review));
const renderTask = (s) => chrome.renderTask(s.task, s.route.name === 'video' ? s.video : null,
  s.docs.object);
store.on('task', renderTask);
store.on('docs', (s, kind) => { if (kind === 'object') renderTask(s); });
store.on('route', renderTask);
store.on('projects', (s) => projects.render(s));
store.on('suggestions', (s) => suggestionsView.render(s));
store.on('review', (s) => suggestionsView.render(s));
suggestionsView.bind('prelabel', () => suggestions.prelabel());
suggestionsView.bind('accept', (s) => suggestions.accept(s));
chrome.bind('help', () => store.setHelp(!store.state.help));
help.bind('close', () => store.setHelp(false));

// --- actions from buttons and keys ----------------------------------------------------------
const actions = {
  next: () => workspace.step(1),
  prev: () => workspace.step(-1),
  'next-step': () => workspace.step(store.state.step),
  'prev-step': () => workspace.step(-store.state.step),
  first: () => store.seek(0),
  last: () => store.seek(Infinity),
  play: () => workspace.togglePlay(),
  'next-key': () => workspace.jumpKeyframe(1),
  'prev-key': () => workspace.jumpKeyframe(-1),
  'next-suspicious': () => workspace.jumpSuspicious(1),
  'prev-suspicious': () => workspace.jumpSuspicious(-1),
  new: () => (store.state.mode === 'objects' ? $('#object-label').focus() : workspace.newTrack()),
  exit: () => workspace.exit(),
  delete: () => workspace.deleteHere(),
  'delete-doc': () => (store.state.mode === 'objects' ? workspace.deleteObject()
    : workspace.deleteTrack()),
  undo: () => workspace.undo(),
  'next-hint': () => workspace.jumpHint('next'),
  'exit-hint': () => workspace.jumpHint('exit'),
  redo: () => workspace.redo(),
  linear: () => workspace.toggleLinear(),
  'select-next': () => workspace.selectRelative(1),
  'select-prev': () => workspace.selectRelative(-1),
  tag: () => document.querySelector('#doc-list li.selected input')?.focus(),
  'zoom-in': () => workspace.views.frame.zoomBy(1.25),
  'zoom-out': () => workspace.views.frame.zoomBy(0.8),
  'zoom-fit': () => workspace.views.frame.fit(),
  follow: () => {
    const p = store.selected('track')?.points[store.state.t];
    if (p) workspace.views.frame.centreOn(p[0], p[1]);
  },
  magnifier: () => store.setDisplay({ magnifier: !store.state.display.magnifier }),
  'stage-objects': () => store.setMode('objects'),
  'stage-points': () => store.setMode('points'),
  help: () => store.setHelp(!store.state.help),
  escape: () => store.setHelp(false),
};
chrome.bind('mode', (mode) => store.setMode(mode));
chrome.bind('new', actions.new);
chrome.bind('exit', actions.exit);
chrome.bind('delete', actions.delete);
chrome.bind('linear', actions.linear);
chrome.bind('newObject', (label) => workspace.newObject(label));
chrome.bind('deleteBox', () => workspace.deleteBox());
chrome.bind('removeTrack', () => workspace.deleteTrack());
chrome.bind('removeObject', () => workspace.deleteObject());
chrome.bind('undo', actions.undo);
chrome.bind('redo', actions.redo);
chrome.bind('nextDue', () => workspace.nextDueBox());
chrome.bind('submit', () => workspace.submit());
chrome.bind('agree', () => workspace.agree());
chrome.bind('correct', () => workspace.startCorrection());
chrome.bind('send', () => workspace.sendCorrection());
chrome.bind('cancel', () => workspace.cancelCorrection());
chrome.bind('comment', (text) => workspace.addComment(text));
chrome.bind('seek', (t) => store.seek(t));
chrome.bind('nextReview', () => nextTask('review'));
chrome.bind('completeTask', (task) => completeTask(task));
chrome.bind('releaseTask', (task) => releaseTask(task));
$('#next-review').addEventListener('click', () => nextTask('review'));
for (const b of document.querySelectorAll('#task-buttons button')) {
  b.addEventListener('click', () => nextTask(b.dataset.kind));
}
projects.bind('createProject', async (name) => {
  try {
    const made = await api.createProject({ name });
    projects.clearNewProject();
    location.hash = `#/projects/${made.id}`;
  } catch (err) {
    chrome.toast(err.detail ?? String(err));
  }
});
projects.bind('upload', (files) => uploadVideos(store.state.project, files));
projects.bind('deleteVideo', async (video) => {
  if (!window.confirm(`Delete ${video.name} and its frames?`)) return;
  try {
    await api.deleteVideo(video.id).catch(async (err) => {
      // 409 with annotations on it: they go too only when the lead says so again.
      const annotated = err.status === 409 && err.detail.includes('discard=true');
      if (!annotated || !window.confirm(`${err.detail}\n\nDelete it anyway?`)) throw err;
      await api.deleteVideo(video.id, true);
    });
    store.notify(`${video.name} is deleted`);
  } catch (err) {
    chrome.toast(err.detail ?? String(err));
  }
  const { project } = store.state;
  if (project) store.setVideos(await api.videos(project.id).catch(() => store.state.videos));
});
projects.bind('double', async (video) => {
  try {
    const marked = await api.markDouble(video.id);
    store.notify(`${video.name}: a double-annotation task with ${marked.queries.length} query `
      + 'points, for someone who has not seen the first round');
  } catch (err) {
    store.notify(err.detail ?? String(err));
  }
});
for (const type of ['pointerdown', 'keydown']) {
  document.addEventListener(type, () => workspace.noteInput(), { capture: true });
}

const KIND_NAMES = { objects: 'objects', points: 'points', review: 'review',
  double: 'double-annotation' };

/** Claim (or resume) a task of `kind` and open it (204: say there is none). */
async function nextTask(kind) {
  try {
    const task = await api.nextTask(kind, store.state.project?.id);
    if (!task) {
      store.notify(`No ${KIND_NAMES[kind]} task for you now`);
      return;
    }
    store.setTask(task);
    const target = kind === 'review' ? `#/videos/${task.video_id}/review/${task.track_id}`
      : `#/videos/${task.video_id}`;
    if (location.hash === target) route();
    else location.hash = target;
  } catch (err) {
    store.notify(err.detail ?? String(err));
  }
}

async function completeTask(task) {
  try {
    await sync.flushAll();
    const saved = store.saveSummary();
    if (saved.state !== 'saved') {
      store.notify('Not completed: some edits are not saved yet; wait for "saved" and try again');
      return;
    }
    const done = await api.completeTask(task.id);
    store.setTask(null);
    workspace.stopHeartbeat();
    store.notify(`Task ${done.id} done: ${KIND_NAMES[done.kind]} complete`);
  } catch (err) {
    store.notify(err.detail ?? String(err));
  }
}

async function releaseTask(task) {
  try {
    await api.releaseTask(task.id);
    store.setTask(null);
    workspace.stopHeartbeat();
    store.notify(`Task ${task.id} is back in the queue`);
  } catch (err) {
    store.notify(err.detail ?? String(err));
  }
}

document.addEventListener('keydown', (e) => {
  if (store.state.route.name !== 'video') return;
  const target = e.target;
  if (target.matches?.('input:not([type=range]):not([type=checkbox]), select, textarea')) return;
  const action = actionFor(e);
  if (!action || (store.state.help && !['help', 'escape'].includes(action))) return;
  e.preventDefault();
  actions[action]();
});
window.addEventListener('beforeunload', (e) => {
  if (store.saveSummary().state !== 'saved') e.preventDefault();
});

// --- routing ------------------------------------------------------------------------------
function show(name) {
  login.show(name === 'login');
  projects.show(name === 'projects');
  dashboard.show(name === 'dashboard');
  annotateRoot.hidden = name !== 'video';
}

async function route() {
  if (store.state.route.name === 'video') await sync.flushAll();
  const parts = location.hash.replace(/^#\/?/, '').split('/').filter(Boolean);
  if (!store.state.session) {
    if (parts[0] !== 'login') store.state.afterLogin = location.hash || '#/projects';
    show('login');
    store.setRoute('login');
    chrome.renderCrumbs([]);
    return;
  }
  try {
    if (parts[0] === 'projects' && parts[2] === 'dashboard') {
      await openDashboard(Number(parts[1]));
    } else if (parts[0] === 'videos' && parts[1]) {
      await openVideo(Number(parts[1]), parts[2] === 'review' ? Number(parts[3]) : null);
    } else {
      await openProjects(parts[0] === 'projects' && parts[1] ? Number(parts[1]) : null);
    }
  } catch (err) {
    chrome.toast(err.detail ?? String(err));
  }
}

async function openProjects(pid) {
  workspace.close();
  show('projects');
  store.setRoute('projects', { pid });
  const list = await api.projects();
  store.setProjects(list);
  const id = pid ?? list[0]?.id ?? null;
  const project = list.find((p) => p.id === id) ?? null;
  store.setProject(project, project ? await api.videos(project.id) : []);
  chrome.renderCrumbs(project ? [['Projects', '#/projects'], [project.name, null]] : []);
  // What a user may do in a project is their role there (project.role), not their account's.
  $('#next-review').hidden = !project || project.role === 'annotator';
  $('#task-buttons').hidden = !project;
  $('#dashboard-link').hidden = !project || project.role !== 'lead';
  if (project) $('#dashboard-link').href = `#/projects/${project.id}/dashboard`;
  pollVideos(project);
}

async function openDashboard(pid) {
  workspace.close();
  show('dashboard');
  store.setRoute('dashboard', { pid });
  await dashboard.open(pid);
}

/** Upload files one after the other into `project`, each with its progress bar; the list
 * shows each video as soon as the server has it, with its ingest progress. */
async function uploadVideos(project, files) {
  const items = files.map((f) => ({ name: `${f.name} → ${project.name}`, fraction: 0,
    status: 'running', error: null }));
  projects.renderUploads(items);
  for (const [i, file] of files.entries()) {
    try {
      await api.uploadVideo(project.id, file, (fraction) => {
        items[i].fraction = fraction;
        projects.renderUploads(items);
      });
      Object.assign(items[i], { fraction: 1, status: 'done' });
    } catch (err) {
      Object.assign(items[i], { status: 'failed', error: err.detail ?? String(err) });
    }
    projects.renderUploads(items);
    if (store.state.route.name === 'projects' && store.state.project?.id === project.id) {
      store.setVideos(await api.videos(project.id).catch(() => store.state.videos));
      pollVideos(project);
    }
  }
}

const VIDEO_POLL_MS = 1500;
let videoPoll = null;
/** Keep the project's video list current while a video's frames or flow are being made. */
function pollVideos(project) {
  videoPoll?.cancel();
  const busy = (videos) => videos.some((v) => !['ready', 'failed'].includes(v.status)
    || !['ready', 'failed'].includes(v.flow_status));
  if (!project || !busy(store.state.videos)) return;
  videoPoll = poll(async () => {
    if (store.state.route.name !== 'projects' || store.state.project?.id !== project.id) {
      return false;
    }
    store.setVideos(await api.videos(project.id));
    return busy(store.state.videos);
  }, { every: VIDEO_POLL_MS });
}

async function openVideo(vid, reviewTrack) {
  show('video');
  delete annotateRoot.dataset.ready;
  store.setRoute('video', { vid, reviewTrack });
  await workspace.open(vid, reviewTrack);
  const { task } = store.state;
  if (task && task.video_id === vid && task.kind !== 'review') {
    workspace.startHeartbeat(task.id);
    const obj = store.docs('object').find((o) => o.id === task.object_id);
    if (obj) store.select('object', obj.key);
  }
  renderTask(store.state);
  annotateRoot.dataset.ready = String(vid); // everything loaded: tests and users may start
  const { project, video } = store.state;
  chrome.renderCrumbs([['Projects', '#/projects'], [project.name, `#/projects/${project.id}`],
    [reviewTrack ? `${video.name} · review` : video.name, null]]);
  chrome.renderSave(store.saveSummary());
}

window.addEventListener('hashchange', route);
chrome.renderSession(store.state.session);
if (!location.hash) location.hash = store.state.session ? '#/projects' : '#/login';
else route();
