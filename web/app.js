// Composition root: builds the store, the API client, the saver, the views and the pages'
// controllers, and wires them: store topics to renders, view events and shortcuts to
// controllers. The pages: login, projects (projects-page.js), the lead's dashboard
// (dashboard-page.js) and the annotation page (workspace/); router.js shows them by the URL.

import { Api, errorText } from './api.js';
import { DashboardPage } from './dashboard-page.js';
import { $ } from './lib/dom.js';
import { actionFor } from './lib/shortcuts.js';
import { ProjectsPage } from './projects-page.js';
import { Router } from './router.js';
import { Store } from './store.js';
import { Sync } from './sync.js';
import { Tasks } from './tasks.js';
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
import { Suggestions } from './workspace/suggestions.js';
import { Workspace } from './workspace/workspace.js';

const store = new Store({ storage: window.localStorage });
const api = new Api({ token: store.state.session?.token ?? null });
const sync = new Sync({ store, api });
const chrome = new ChromeView(document);
const login = new LoginView($('#login-view'));
const help = new HelpView($('#help-overlay'));
const suggestionsView = new SuggestionsView($('.side.left'));
const suggestions = new Suggestions({ store, api }); // TAP-Net pre-labels
const workspace = new Workspace({
  store, api, sync, suggestions, root: $('#annotate-view'),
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
const projectsView = new ProjectsView($('#projects-view'));
const projectsPage = new ProjectsPage({ store, api, chrome, view: projectsView,
  controls: { nextReview: $('#next-review'), taskButtons: $('#task-buttons'),
    dashboardLink: $('#dashboard-link') } });
const router = new Router({
  store, sync, onError: (err) => chrome.toast(errorText(err)),
  pages: {
    login: { show: (visible) => login.show(visible), open: () => chrome.renderCrumbs([]) },
    projects: projectsPage,
    dashboard: new DashboardPage({ store, api, chrome, $ }),
    video: workspace,
  },
});
const tasks = new Tasks({ store, api, sync, go: (hash) => router.go(hash) });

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
    login.render({ error: errorText(err) });
  }
});
chrome.bind('logout', async () => {
  await sync.flushAll();
  await api.logout().catch(() => {});
  api.token = null;
  store.setSession(null);
  location.hash = '#/login';
});

// --- store topics to renders ----------------------------------------------------------------
store.on('session', (s) => chrome.renderSession(s.session));
store.on('save', () => chrome.renderSave(store.saveSummary()));
store.on('notice', (s) => chrome.toast(s.notice));
store.on('help', (s) => help.render(s.help));
store.on('history', () => chrome.renderHistory(store.history));
store.on('review', (s) => chrome.renderReview(s.review));
store.on('task', () => workspace.renderTask());
store.on('docs', (s, kind) => { if (kind === 'object') workspace.renderTask(); });
store.on('route', () => workspace.renderTask());
store.on('projects', (s) => projectsView.render(s));
store.on('suggestions', (s) => suggestionsView.render(s));
store.on('review', (s) => suggestionsView.render(s));

// --- actions from buttons and keys ----------------------------------------------------------
const { playback, editing, undo, review, hints, heartbeat } = workspace;
const { frame } = workspace.views;
const actions = {
  next: () => playback.step(1),
  prev: () => playback.step(-1),
  'next-step': () => playback.step(store.state.step),
  'prev-step': () => playback.step(-store.state.step),
  first: () => store.seek(0),
  last: () => store.seek(Infinity),
  play: () => playback.toggle(),
  'next-key': () => playback.jumpKeyframe(1),
  'prev-key': () => playback.jumpKeyframe(-1),
  'next-suspicious': () => review.jumpSuspicious(1),
  'prev-suspicious': () => review.jumpSuspicious(-1),
  new: () => (store.state.mode === 'objects' ? $('#object-label').focus() : editing.newTrack()),
  exit: () => editing.exit(),
  delete: () => editing.deleteHere(),
  'delete-doc': () => (store.state.mode === 'objects' ? undo.deleteObject()
    : undo.deleteTrack()),
  undo: () => undo.undo(),
  'next-hint': () => hints.jump('next'),
  'exit-hint': () => hints.jump('exit'),
  redo: () => undo.redo(),
  linear: () => editing.toggleLinear(),
  'select-next': () => editing.selectRelative(1),
  'select-prev': () => editing.selectRelative(-1),
  tag: () => document.querySelector('#doc-list li.selected input')?.focus(),
  'zoom-in': () => frame.zoomBy(1.25),
  'zoom-out': () => frame.zoomBy(0.8),
  'zoom-fit': () => frame.fit(),
  follow: () => {
    const p = store.selected('track')?.points[store.state.t];
    if (p) frame.centreOn(p[0], p[1]);
  },
  magnifier: () => store.setDisplay({ magnifier: !store.state.display.magnifier }),
  'stage-objects': () => store.setMode('objects'),
  'stage-points': () => store.setMode('points'),
  help: () => store.setHelp(!store.state.help),
  escape: () => store.setHelp(false),
};
chrome.bind('help', () => store.setHelp(!store.state.help));
help.bind('close', () => store.setHelp(false));
chrome.bind('mode', (mode) => store.setMode(mode));
chrome.bind('new', actions.new);
chrome.bind('exit', actions.exit);
chrome.bind('delete', actions.delete);
chrome.bind('linear', actions.linear);
chrome.bind('newObject', (label) => editing.newObject(label));
chrome.bind('deleteBox', () => editing.deleteBox());
chrome.bind('removeTrack', () => undo.deleteTrack());
chrome.bind('removeObject', () => undo.deleteObject());
chrome.bind('undo', actions.undo);
chrome.bind('redo', actions.redo);
chrome.bind('nextDue', () => editing.nextDueBox());
chrome.bind('submit', () => review.submit());
chrome.bind('agree', () => review.agree());
chrome.bind('correct', () => review.startCorrection());
chrome.bind('send', () => review.sendCorrection());
chrome.bind('cancel', () => review.cancelCorrection());
chrome.bind('comment', (text) => review.addComment(text));
chrome.bind('seek', (t) => store.seek(t));
chrome.bind('nextReview', () => tasks.next('review'));
chrome.bind('completeTask', (task) => tasks.complete(task));
chrome.bind('releaseTask', (task) => tasks.release(task));
suggestionsView.bind('prelabel', () => suggestions.prelabel());
suggestionsView.bind('accept', (s) => suggestions.accept(s));
$('#next-review').addEventListener('click', () => tasks.next('review'));
for (const b of document.querySelectorAll('#task-buttons button')) {
  b.addEventListener('click', () => tasks.next(b.dataset.kind));
}
for (const type of ['pointerdown', 'keydown']) {
  document.addEventListener(type, () => heartbeat.noteInput(), { capture: true });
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

chrome.renderSession(store.state.session);
router.start();
