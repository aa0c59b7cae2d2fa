// Tiny DOM helpers: elements are built with properties and text nodes, never innerHTML.

/** h('button', {class: 'x', dataset: {testid: 'y'}, onclick}, 'text', child, ...) */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs ?? {})) {
    if (value === undefined || value === null || value === false) continue;
    if (name === 'class') el.className = value;
    else if (name === 'dataset') Object.assign(el.dataset, value);
    else if (name.startsWith('on')) el.addEventListener(name.slice(2), value);
    else if (name in el && typeof value !== 'string') el[name] = value;
    else el.setAttribute(name, value === true ? '' : value);
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export function $(selector, root = document) {
  return root.querySelector(selector);
}

export function clear(el) {
  el.replaceChildren();
  return el;
}

/** A labelled <select name=name> of `options` ([value, text] pairs) with a test id. */
export function labelledSelect(label, name, options, testid) {
  return h('label', {}, `${label} `, h('select', { name, dataset: { testid } },
    ...options.map(([value, text]) => h('option', { value }, text))));
}

export const PALETTE = ['#4cc9f0', '#f72585', '#b8f35b', '#ffb703', '#c77dff', '#ff6b35',
  '#2ec4b6', '#ff99c8', '#e9ff70', '#90e0ef'];

export function colorOf(index) {
  return PALETTE[((index % PALETTE.length) + PALETTE.length) % PALETTE.length];
}

/** A progress bar: `text` and the percentage while it runs; `status` 'ready' or 'done' fills
 * it green, 'failed' red, with `error` as its tooltip. */
export function progressBar(text, fraction, status, error) {
  const done = status === 'ready' || status === 'done';
  const failed = status === 'failed';
  const pct = Math.round(Math.max(0, Math.min(1, fraction ?? 0)) * 100);
  const fill = h('i');
  fill.style.width = `${pct}%`;
  return h('div', { class: `bar${done ? ' done' : ''}${failed ? ' failed' : ''}`,
    role: 'progressbar', 'aria-valuenow': String(pct), title: error ?? '' },
  fill, h('span', {}, done || failed ? text : `${text} ${pct}%`));
}
