// The label info panel: tracks (tag, state, save state) or objects (label, boxes done), and
// for a lead the deleted ones of this video. Events: select key, tag {key, tag}, label
// {key, label}, restore {kind, id}.

import { clear, colorOf, h } from '../lib/dom.js';

export class DocListView {
  constructor({ list, heading }) {
    Object.assign(this, { list, heading });
    this.handlers = {};
  }

  bind(event, handler) { this.handlers[event] = handler; }

  fire(event, detail) { this.handlers[event]?.(detail); }

  render({ mode, tracks, objects, selectedTrack, selectedObject, readOnly, boxInfo,
    deleted = { track: [], object: [] } }) {
    const editing = this.list.contains(document.activeElement) ? document.activeElement : null;
    if (editing?.dataset.key) return; // keep the input the annotator is typing in
    clear(this.list);
    if (mode === 'objects') {
      this.heading.textContent = `Objects (${objects.length})`;
      for (const o of objects) this.list.append(this.objectRow(o, o.key === selectedObject, boxInfo));
      if (!objects.length) this.list.append(h('li', { class: 'muted' }, 'No objects: NEW object.'));
    } else {
      this.heading.textContent = `Tracks (${tracks.length})`;
      for (const tr of tracks) this.list.append(this.trackRow(tr, tr.key === selectedTrack, readOnly));
      if (!tracks.length) this.list.append(h('li', { class: 'muted' }, 'No tracks: press NEW.'));
    }
    const kind = mode === 'objects' ? 'object' : 'track';
    if (deleted[kind].length) {
      this.list.append(h('li', { class: 'muted deleted-heading' }, `Deleted (${deleted[kind].length})`));
      for (const d of deleted[kind]) this.list.append(this.deletedRow(kind, d));
    }
  }

  deletedRow(kind, d) {
    const name = kind === 'object' ? d.label : d.tag || `track ${d.id}`;
    const restore = h('button', { type: 'button', dataset: { testid: 'restore' },
      title: `Bring ${name} back as it was` }, 'Restore');
    restore.addEventListener('click', () => this.fire('restore', { kind, id: d.id }));
    return h('li', { class: 'muted deleted', dataset: { testid: 'deleted-row' } },
      h('span', {}, `${name} · #${d.id}`), restore);
  }

  trackRow(tr, selected, readOnly) {
    const input = h('input', { value: tr.tag, placeholder: 'tag', maxlength: '200',
      dataset: { key: String(tr.key), testid: 'track-tag' }, readOnly,
      title: 'Tag (press Enter to keep)' });
    input.addEventListener('change', () => this.fire('tag', { key: tr.key, tag: input.value }));
    input.addEventListener('keydown', (e) => {
      if (e.key === 'Enter' || e.key === 'Escape') input.blur();
      e.stopPropagation();
    });
    const nKeys = tr.keyframes.length;
    const meta = `${tr.id === null ? 'new' : `#${tr.id} r${tr.revision}`} · ${nKeys} keyframes`
      + ` · ${tr.interpolation}${tr.objectLabel ? ` · ${tr.objectLabel}` : ''}`;
    return this.row(tr, selected, input, [h('span', { class: 'badge' }, tr.state ?? 'draft'),
      tr.save !== 'saved' ? h('span', { class: `badge ${tr.save}` }, tr.save) : null], meta);
  }

  objectRow(o, selected, boxInfo) {
    const input = h('input', { value: o.label, maxlength: '200', dataset: { key: String(o.key) } });
    input.addEventListener('change', () => {
      if (input.value.trim()) this.fire('label', { key: o.key, label: input.value.trim() });
    });
    input.addEventListener('keydown', (e) => {
      if (e.key === 'Enter' || e.key === 'Escape') input.blur();
      e.stopPropagation();
    });
    const { drawn, due } = boxInfo(o);
    return this.row(o, selected, input,
      [o.save !== 'saved' ? h('span', { class: `badge ${o.save}` }, o.save) : null],
      `${drawn} boxes drawn · ${due} due frames missing`);
  }

  row(doc, selected, input, badges, meta) {
    const swatch = h('span', { class: 'swatch' });
    swatch.style.background = colorOf(doc.colorIndex);
    const li = h('li', { class: selected ? 'selected' : '', dataset: { testid: 'track-row' } },
      swatch, input, h('span', {}, ...badges), h('span', { class: 'meta' }, meta));
    li.addEventListener('click', (e) => {
      if (e.target !== input) this.fire('select', doc.key);
    });
    input.addEventListener('focus', () => this.fire('select', doc.key));
    return li;
  }
}
