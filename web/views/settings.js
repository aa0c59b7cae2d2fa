// The lead's project settings on the dashboard: its name, the workflow numbers, the review order
// (PATCH /api/projects/P), sent as one change of the fields that differ (event save,
// changes); the project's members, whose role in the project a lead changes (event
// updateMember, member, role) or who are taken out (event removeMember, member), and a form
// that adds one (event addMember, {username, role}); and, for an account with the lead role,
// the team: every user, whose role, active flag and password a lead changes (event
// updateUser, user, change), and a form that adds one (event addUser, {username, role,
// password}). Text goes in as text nodes only.

import { clear, h } from '../lib/dom.js';

// [field, label, help, min, max] for the numbers ProjectUpdate takes.
const NUMBERS = [
  ['max_objects', 'objects per video', 'most objects annotators select in a video', 1, 100],
  ['points_per_object', 'points per object', 'points tracked on each object', 1, 100],
  ['box_interval', 'box every … frames', 'a box is due every this many frames', 1, 10000],
  ['min_review_rounds', 'review rounds', 'rounds a track goes through at least', 1, 100],
  ['lease_minutes', 'task lease (min)', 'a claimed task is freed after this long unheard', 1,
    10080],
  ['idle_seconds', 'idle after (s)', 'a gap longer than this is not counted as active time', 1,
    86400],
];
const ORDERS = [['submitted', 'oldest submission first'],
  ['model_score', 'most suspicious first (TAP-Net score)']];
const ROLES = ['annotator', 'reviewer', 'lead'];

export class SettingsView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.project = null;
    const numbers = NUMBERS.map(([name, label, help, min, max]) => h('label', { title: help },
      `${label} `, h('input', { type: 'number', name, min: String(min), max: String(max),
        step: '1', required: true, dataset: { testid: `setting-${name}` } })));
    this.form = h('form', { class: 'settings-form', dataset: { testid: 'project-settings' } },
      h('label', { class: 'wide' }, 'name ', h('input', { name: 'name', required: true,
        maxlength: '200', dataset: { testid: 'setting-name' } })),
      ...numbers,
      h('label', {}, 'review order ', h('select', { name: 'review_order',
        dataset: { testid: 'setting-review_order' } },
      ...ORDERS.map(([value, text]) => h('option', { value }, text)))),
      h('label', { class: 'wide' }, 'description ', h('textarea', { name: 'description',
        rows: 2, maxlength: '10000', dataset: { testid: 'setting-description' } })),
      h('button', { type: 'submit', dataset: { testid: 'settings-save' } }, 'Save settings'));
    this.form.addEventListener('submit', (e) => {
      e.preventDefault();
      const changes = this.changes();
      if (Object.keys(changes).length) this.handlers.save?.(changes);
    });
    this.people = h('div', { dataset: { testid: 'people' } });
    this.userForm = h('form', { class: 'inline-form', dataset: { testid: 'add-user' } },
      h('input', { name: 'username', placeholder: 'user name', required: true, maxlength: '64',
        pattern: '[A-Za-z0-9_.@\\-]+', title: 'letters, digits and _ . @ -',
        autocomplete: 'off', dataset: { testid: 'add-user-name' } }),
      h('select', { name: 'role', dataset: { testid: 'add-user-role' } },
        ...ROLES.map((r) => h('option', { value: r }, r))),
      h('input', { name: 'password', type: 'password', placeholder: 'password (8+ characters)',
        minlength: '8', required: true, autocomplete: 'new-password',
        dataset: { testid: 'add-user-password' } }),
      h('button', { type: 'submit', dataset: { testid: 'add-user-submit' } }, 'Add user'));
    this.userForm.addEventListener('submit', (e) => {
      e.preventDefault();
      const f = this.userForm.elements;
      this.handlers.addUser?.({ username: f.username.value, role: f.role.value,
        password: f.password.value });
    });
    this.members = h('div', { dataset: { testid: 'members' } });
    this.memberForm = h('form', { class: 'inline-form', dataset: { testid: 'add-member' } },
      h('input', { name: 'username', placeholder: 'user name', required: true, maxlength: '64',
        autocomplete: 'off', dataset: { testid: 'add-member-name' } }),
      h('select', { name: 'role', dataset: { testid: 'add-member-role' } },
        ...ROLES.map((r) => h('option', { value: r }, r))),
      h('button', { type: 'submit', dataset: { testid: 'add-member-submit' } }, 'Add member'));
    this.memberForm.addEventListener('submit', (e) => {
      e.preventDefault();
      const f = this.memberForm.elements;
      this.handlers.addMember?.({ username: f.username.value.trim(), role: f.role.value });
    });
    this.team = h('div', {}, h('h3', {}, 'Team (every user)'), this.people, this.userForm);
    root.append(h('h3', {}, 'Project settings'), this.form,
      h('h3', {}, 'Members of this project'), this.members, this.memberForm, this.team);
  }

  bind(event, handler) { this.handlers[event] = handler; }

  /** The fields whose value differs from the project's. */
  changes() {
    const f = this.form.elements;
    const out = {};
    for (const [name] of NUMBERS) {
      const value = Number(f[name].value);
      if (value !== this.project[name]) out[name] = value;
    }
    if (f.review_order.value !== this.project.review_order) {
      out.review_order = f.review_order.value;
    }
    if (f.description.value !== this.project.description) out.description = f.description.value;
    if (f.name.value.trim() !== this.project.name) out.name = f.name.value.trim();
    return out;
  }

  render(project) {
    this.project = project;
    const f = this.form.elements;
    for (const [name] of NUMBERS) f[name].value = String(project[name]);
    f.review_order.value = project.review_order;
    f.description.value = project.description;
    f.name.value = project.name;
  }

  renderTeam(users) {
    const row = (u) => {
      const role = h('select', { dataset: { testid: 'user-role' } },
        ...ROLES.map((r) => h('option', { value: r }, r)));
      role.value = u.role;
      role.addEventListener('change', () => this.handlers.updateUser?.(u, { role: role.value }));
      const active = h('input', { type: 'checkbox', checked: u.active,
        dataset: { testid: 'user-active' }, title: 'unticked: this user cannot sign in' });
      active.addEventListener('change', () => this.handlers.updateUser?.(u,
        { active: active.checked }));
      const password = h('button', { type: 'button', class: 'link',
        dataset: { testid: 'user-password' }, onclick: () => {
          const value = window.prompt(`New password for ${u.username} (8+ characters):`);
          if (value) this.handlers.updateUser?.(u, { password: value });
        } }, 'new password');
      return h('tr', { dataset: { testid: 'user-row', user: u.username,
        active: String(u.active) } },
        h('td', {}, u.username), h('td', {}, role), h('td', {}, active), h('td', {}, password));
    };
    clear(this.people).append(h('table', { class: 'dash' },
      h('thead', {}, h('tr', {}, ...['user', 'role', 'active', ''].map((x) => h('th', {}, x)))),
      h('tbody', {}, ...users.map(row))));
  }

  clearUserForm() { this.userForm.reset(); }

  clearMemberForm() { this.memberForm.reset(); }

  /** `members` of GET /api/projects/P/members. */
  renderMembers(members) {
    const row = (m) => {
      const role = h('select', { dataset: { testid: 'member-role' } },
        ...ROLES.map((r) => h('option', { value: r }, r)));
      role.value = m.role;
      role.addEventListener('change', () => this.handlers.updateMember?.(m, role.value));
      const remove = h('button', { type: 'button', class: 'link',
        dataset: { testid: 'member-remove' }, title: 'Take them out of this project (their work stays)',
        onclick: () => this.handlers.removeMember?.(m) }, 'remove');
      return h('tr', { dataset: { testid: 'member-row', user: m.username } },
        h('td', {}, m.username + (m.active ? '' : ' (inactive)')), h('td', {}, role),
        h('td', {}, remove));
    };
    clear(this.members).append(h('table', { class: 'dash' },
      h('thead', {}, h('tr', {}, ...['member', 'role here', ''].map((x) => h('th', {}, x)))),
      h('tbody', {}, ...members.map(row))));
  }

  /** Every user (GET /api/users), or null for an account without the lead role. */
  renderUsers(users) {
    this.team.hidden = users === null;
    if (users !== null) this.renderTeam(users);
  }
}
