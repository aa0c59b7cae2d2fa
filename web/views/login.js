// Sign-in form. Events: submit {username, password}.

export class LoginView {
  constructor(root) {
    this.root = root;
    this.form = root.querySelector('#login-form');
    this.error = root.querySelector('#login-error');
    this.handlers = {};
    this.form.addEventListener('submit', (e) => {
      e.preventDefault();
      const data = new FormData(this.form);
      this.handlers.submit?.({ username: data.get('username'), password: data.get('password') });
    });
  }

  bind(event, handler) { this.handlers[event] = handler; }

  render({ error = '', busy = false } = {}) {
    this.error.textContent = error;
    this.form.querySelector('button').disabled = busy;
  }

  show(visible) {
    this.root.hidden = !visible;
    if (visible) this.form.querySelector('input').focus();
  }
}
