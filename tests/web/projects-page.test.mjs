// projects-page.js: which video lists are still being made (and so polled), and opening a
// project against a fake API: its videos, the crumbs, and the buttons its role allows.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ProjectsPage, busy } from '../../web/projects-page.js';
import { Store } from '../../web/store.js';

test('a list is busy while a video is ingesting or its flow is being computed', () => {
  const ready = { status: 'ready', flow_status: 'ready' };
  assert.equal(busy([]), false);
  assert.equal(busy([ready, { status: 'failed', flow_status: 'failed' }]), false);
  assert.equal(busy([ready, { status: 'running', flow_status: 'queued' }]), true);
  assert.equal(busy([{ status: 'ready', flow_status: 'running' }]), true);
});

function setup(projects) {
  const store = new Store();
  const crumbs = [];
  const videos = { 1: [{ id: 10, status: 'ready', flow_status: 'ready' }], 2: [] };
  const api = { projects: async () => projects, videos: async (pid) => videos[pid] };
  const view = { bind: () => {}, show: () => {} };
  const control = () => ({ hidden: false, href: '' });
  const controls = { nextReview: control(), taskButtons: control(), dashboardLink: control() };
  const page = new ProjectsPage({ store, api, view, controls,
    chrome: { renderCrumbs: (c) => crumbs.push(c) } });
  return { store, crumbs, page, controls };
}

test('open shows the project asked for (else the first) with what its role may do', async () => {
  const projects = [{ id: 1, name: 'one', role: 'annotator' }, { id: 2, name: 'two',
    role: 'lead' }];
  const { store, crumbs, page, controls } = setup(projects);
  await page.open({ pid: null });
  assert.equal(store.state.project.id, 1);
  assert.deepEqual(store.state.videos.map((v) => v.id), [10]);
  assert.deepEqual(crumbs.at(-1), [['Projects', '#/projects'], ['one', null]]);
  assert.deepEqual([controls.nextReview.hidden, controls.taskButtons.hidden,
    controls.dashboardLink.hidden], [true, false, true]);
  await page.open({ pid: 2 });
  assert.equal(store.state.project.id, 2);
  assert.deepEqual([controls.nextReview.hidden, controls.dashboardLink.hidden], [false, false]);
  assert.equal(controls.dashboardLink.href, '#/projects/2/dashboard');
});

test('with no project there is nothing to claim or lead', async () => {
  const { store, crumbs, page, controls } = setup([]);
  await page.open({ pid: null });
  assert.equal(store.state.project, null);
  assert.deepEqual(crumbs.at(-1), []);
  assert.deepEqual([controls.nextReview.hidden, controls.taskButtons.hidden,
    controls.dashboardLink.hidden], [true, true, true]);
});

test('a later open wins over an earlier one whose answers come late', async () => {
  const projects = [{ id: 1, name: 'one', role: 'lead' }, { id: 2, name: 'two', role: 'lead' }];
  const { store, page } = setup(projects);
  let release;
  const late = new Promise((resolve) => { release = resolve; });
  const videos = page.api.videos;
  page.api.videos = async (pid) => (pid === 1 ? late.then(() => videos(1)) : videos(pid));
  const first = page.open({ pid: 1 });
  await page.open({ pid: 2 });
  release();
  await first;
  assert.equal(store.state.project.id, 2);
  assert.deepEqual(store.state.videos, []);
});

test('while another project opens, the shown one\'s videos are not left to click', async () => {
  const projects = [{ id: 1, name: 'one', role: 'lead' }, { id: 2, name: 'two', role: 'lead' }];
  const { store, page } = setup(projects);
  await page.open({ pid: 1 });
  let shownWhileLoading;
  page.api.projects = async () => { shownWhileLoading = store.state.videos; return projects; };
  await page.open({ pid: 2 });
  assert.deepEqual(shownWhileLoading, []);
});
