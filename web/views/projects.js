// Projects and the selected project's videos, with ingest and flow progress bars; for leads
// a button per ready video to mark it for double annotation (event double, video id).

import { clear, h, progressBar } from '../lib/dom.js';

export class ProjectsView {
  constructor(root) {
    this.root = root;
    this.projectList = root.querySelector('#project-list');
    this.videoList = root.querySelector('#video-list');
    this.heading = root.querySelector('#video-heading');
    this.handlers = {};
  }

  bind(event, handler) { this.handlers[event] = handler; }

  show(visible) { this.root.hidden = !visible; }

  render({ projects, project, videos, session }) {
    clear(this.projectList).append(...projects.map((p) => h('li', {},
      h('a', { href: `#/projects/${p.id}`, class: p.id === project?.id ? 'current' : '' }, p.name))));
    if (!projects.length) this.projectList.append(h('li', { class: 'muted' }, 'No projects yet.'));
    this.heading.textContent = project ? `Videos of ${project.name}` : 'Videos';
    clear(this.videoList);
    if (!project) {
      this.videoList.append(h('li', { class: 'muted' }, 'Choose a project.'));
      return;
    }
    if (!videos.length) this.videoList.append(h('li', { class: 'muted' }, 'No videos yet.'));
    const lead = session?.user.role === 'lead';
    for (const v of videos) {
      const row = videoRow(v);
      if (lead && v.status === 'ready') {
        row.append(h('button', { type: 'button', class: 'link', dataset: { testid: 'mark-double' },
          title: 'A second annotator tracks the first round\'s query points independently, '
            + 'for the agreement report', onclick: () => this.handlers.double?.(v) },
        'double-annotate'));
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
  return h('li', {}, name, h('span', { class: 'muted' }, size),
    progressBar(`frames ${v.status}`, ready ? 1 : v.progress, v.status, v.error),
    progressBar(`flow ${v.flow_status}`, v.flow_status === 'ready' ? 1 : v.flow_progress, v.flow_status,
      v.flow_error));
}
