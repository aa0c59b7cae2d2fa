// Projects and the selected project's videos, with ingest and flow progress bars. For leads:
// a form to create a project (event createProject, name), a file picker that adds videos
// (event upload, File[]) with a progress bar per upload (renderUploads), a button per
// ready video to mark it for double annotation (event double, video), and one per video that
// deletes it (event deleteVideo, video).

import { clear, h, progressBar } from '../lib/dom.js';

export class ProjectsView {
  constructor(root) {
    this.root = root;
    this.projectList = root.querySelector('#project-list');
    this.videoList = root.querySelector('#video-list');
    this.heading = root.querySelector('#video-heading');
    this.newProject = root.querySelector('#new-project');
    this.addVideos = root.querySelector('#add-videos');
    this.uploads = root.querySelector('#upload-status');
    this.handlers = {};
    this.newProject.addEventListener('submit', (e) => {
      e.preventDefault();
      const name = this.newProject.elements.name.value.trim();
      if (name) this.handlers.createProject?.(name);
    });
    const picker = this.addVideos.querySelector('input[type=file]');
    picker.addEventListener('change', () => {
      const files = [...picker.files];
      picker.value = '';
      if (files.length) this.handlers.upload?.(files);
    });
  }

  /** Uploads in progress or finished: [{name, fraction, status: 'running'|'done'|'failed',
   * error}]. */
  renderUploads(items) {
    clear(this.uploads).append(...items.map((u) => h('div', { dataset: { testid: 'upload',
      status: u.status } }, progressBar(u.status === 'failed' ? `${u.name}: ${u.error}`
      : `upload ${u.name}`, u.fraction, u.status, u.error))));
  }

  clearNewProject() { this.newProject.reset(); }

  bind(event, handler) { this.handlers[event] = handler; }

  show(visible) { this.root.hidden = !visible; }

  render({ projects, project, videos, session }) {
    clear(this.projectList).append(...projects.map((p) => h('li', {},
      h('a', { href: `#/projects/${p.id}`, class: p.id === project?.id ? 'current' : '' }, p.name))));
    if (!projects.length) this.projectList.append(h('li', { class: 'muted' }, 'No projects yet.'));
    this.heading.textContent = project ? `Videos of ${project.name}` : 'Videos';
    // Creating projects is for accounts with the lead role; the rest, for leads of the project.
    this.newProject.hidden = session?.user.role !== 'lead';
    const lead = project?.role === 'lead';
    this.addVideos.hidden = !lead;
    clear(this.videoList);
    if (!project) {
      this.videoList.append(h('li', { class: 'muted' }, 'Choose a project.'));
      return;
    }
    if (!videos.length) this.videoList.append(h('li', { class: 'muted' }, 'No videos yet.'));
    for (const v of videos) {
      const row = videoRow(v);
      const actions = h('span', { class: 'actions' });
      row.append(actions);
      if (lead && v.status === 'ready') {
        actions.append(h('button', { type: 'button', class: 'link', dataset: { testid: 'mark-double' },
          title: 'A second annotator tracks the first round\'s query points independently, '
            + 'for the agreement report', onclick: () => this.handlers.double?.(v) },
        'double-annotate'));
      }
      if (lead) {
        actions.append(h('button', { type: 'button', class: 'link', dataset: { testid: 'delete-video' },
          title: 'Delete the video and its frames (you are asked again before annotations go)',
          onclick: () => this.handlers.deleteVideo?.(v) }, 'delete'));
      }
      this.videoList.append(row);
    }
  }
}

function videoRow(v) {
  const ready = v.status === 'ready';
  const name = ready
    ? h('a', { href: `#/videos/${v.id}`, dataset: { testid: 'video-link' } }, v.name)
    : h('span', { dataset: { testid: 'video-link' }, title: 'not ready yet' }, v.name);
  const size = v.width ? `${v.width}×${v.height} · ${v.n_frames} fr` : '';
  const warning = v.warning ? h('span', { class: 'warning', title: v.warning,
    dataset: { testid: 'video-warning' } }, `⚠ ${v.warning}`) : '';
  return h('li', {}, name, h('span', { class: 'muted' }, size), warning,
    progressBar(`frames ${v.status}`, ready ? 1 : v.progress, v.status, v.error),
    progressBar(`flow ${v.flow_status}`, v.flow_status === 'ready' ? 1 : v.flow_progress, v.flow_status,
      v.flow_error));
}
