// The projects page's controller: opens a project (its videos, the task buttons, the
// dashboard link), turns the page's events into API calls (create a project, upload videos,
// delete a video, mark one for double annotation), and polls the video list while a
// video's frames or flow are being made. Errors go to a toast.

import { discardIfAsked, errorText } from './api.js';
import { poll } from './lib/poll.js';
import { settled } from './lib/status.js';

const VIDEO_POLL_MS = 1500;

/** Is a video still being ingested, or its flow computed? */
export const busy = (videos) => videos.some((v) => !settled(v.status)
  || !settled(v.flow_status));

export class ProjectsPage {
  /** `view`: the ProjectsView; `controls`: the task buttons and the dashboard link. */
  constructor({ store, api, chrome, view, controls }) {
    Object.assign(this, { store, api, chrome, view, controls });
    this.videoPoll = null;
    this.opening = null;
    this.bindView();
  }

  show(visible) { this.view.show(visible); }

  async open({ pid }) {
    const { store, api, controls } = this;
    // A later open supersedes this one: its answers, arriving late, must not replace what
    // the later one shows. Another project's videos are not left to click while it loads.
    const opening = (this.opening = {});
    if (store.state.project && store.state.project.id !== pid) store.setVideos([]);
    const list = await api.projects();
    if (this.opening !== opening) return;
    store.setProjects(list);
    const id = pid ?? list[0]?.id ?? null;
    const project = list.find((p) => p.id === id) ?? null;
    const videos = project ? await api.videos(project.id) : [];
    if (this.opening !== opening) return;
    store.setProject(project, videos);
    this.chrome.renderCrumbs(project ? [['Projects', '#/projects'], [project.name, null]] : []);
    // What a user may do in a project is their role there (project.role), not their account's.
    controls.nextReview.hidden = !project || project.role === 'annotator';
    controls.taskButtons.hidden = !project;
    controls.dashboardLink.hidden = !project || project.role !== 'lead';
    if (project) controls.dashboardLink.href = `#/projects/${project.id}/dashboard`;
    this.pollVideos(project);
  }

  /** Still showing `project`? (The poll and late answers stop when not.) */
  current(project) {
    const { route, project: shown } = this.store.state;
    return route.name === 'projects' && shown?.id === project.id;
  }

  async refreshVideos(project) {
    this.store.setVideos(await this.api.videos(project.id).catch(() => this.store.state.videos));
  }

  /** Keep the project's video list current while a video's frames or flow are being made. */
  pollVideos(project) {
    this.videoPoll?.cancel();
    if (!project || !busy(this.store.state.videos)) return;
    this.videoPoll = poll(async () => {
      if (!this.current(project)) return false;
      this.store.setVideos(await this.api.videos(project.id));
      return busy(this.store.state.videos);
    }, { every: VIDEO_POLL_MS });
  }

  /** Upload files one after the other into `project`, each with its progress bar; the list
   * shows each video as soon as the server has it, with its ingest progress. */
  async upload(project, files) {
    const { api, view } = this;
    const items = files.map((f) => ({ name: `${f.name} → ${project.name}`, fraction: 0,
      status: 'running', error: null }));
    view.renderUploads(items);
    for (const [i, file] of files.entries()) {
      try {
        await api.uploadVideo(project.id, file, (fraction) => {
          items[i].fraction = fraction;
          view.renderUploads(items);
        });
        Object.assign(items[i], { fraction: 1, status: 'done' });
      } catch (err) {
        Object.assign(items[i], { status: 'failed', error: errorText(err) });
      }
      view.renderUploads(items);
      if (this.current(project)) {
        await this.refreshVideos(project);
        this.pollVideos(project);
      }
    }
  }

  async deleteVideo(video) {
    const { api, store } = this;
    if (!window.confirm(`Delete ${video.name} and its frames?`)) return;
    try {
      // With annotations on it, they go too only when the lead says so again.
      await discardIfAsked((discard) => api.deleteVideo(video.id, discard),
        (detail) => window.confirm(`${detail}\n\nDelete it anyway?`));
      store.notify(`${video.name} is deleted`);
    } catch (err) {
      this.chrome.toast(errorText(err));
    }
    const { project } = store.state;
    if (project) await this.refreshVideos(project);
  }

  async markDouble(video) {
    try {
      const marked = await this.api.markDouble(video.id);
      this.store.notify(`${video.name}: a double-annotation task with ${marked.queries.length} `
        + 'query points, for someone who has not seen the first round');
    } catch (err) {
      this.store.notify(errorText(err));
    }
  }

  bindView() {
    const { view } = this;
    view.bind('createProject', async (name) => {
      try {
        const made = await this.api.createProject({ name });
        view.clearNewProject();
        location.hash = `#/projects/${made.id}`;
      } catch (err) {
        this.chrome.toast(errorText(err));
      }
    });
    view.bind('upload', (files) => this.upload(this.store.state.project, files));
    view.bind('deleteVideo', (video) => this.deleteVideo(video));
    view.bind('double', (video) => this.markDouble(video));
  }
}
