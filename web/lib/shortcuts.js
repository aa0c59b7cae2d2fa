// Keyboard shortcuts: one table, read by the key handler, the help overlay and docs/annotating.md.
// A binding is a key (KeyboardEvent.key) with optional "Shift+" / "Ctrl+" prefixes.

export const SHORTCUTS = [
  { group: 'Frames', keys: ['ArrowRight', 'd'], action: 'next', help: 'Next frame' },
  { group: 'Frames', keys: ['ArrowLeft', 'a'], action: 'prev', help: 'Previous frame' },
  { group: 'Frames', keys: ['Shift+ArrowRight', 'Shift+D'], action: 'next-step',
    help: 'Forward by the step (default 10)' },
  { group: 'Frames', keys: ['Shift+ArrowLeft', 'Shift+A'], action: 'prev-step',
    help: 'Back by the step' },
  { group: 'Frames', keys: ['Home'], action: 'first', help: 'First frame' },
  { group: 'Frames', keys: ['End'], action: 'last', help: 'Last frame' },
  { group: 'Frames', keys: [' '], action: 'play', help: 'Play / pause' },
  { group: 'Frames', keys: [']'], action: 'next-key', help: 'Next keyframe of the track' },
  { group: 'Frames', keys: ['['], action: 'prev-key', help: 'Previous keyframe of the track' },
  { group: 'Tracks', keys: ['n'], action: 'new', help: 'NEW track (or object in stage 1)' },
  { group: 'Tracks', keys: ['e'], action: 'exit', help: 'EXIT: this frame is the last visible' },
  { group: 'Tracks', keys: ['Delete', 'Backspace'], action: 'delete',
    help: 'Delete the keyframe (or box) on this frame' },
  { group: 'Tracks', keys: ['Shift+Delete'], action: 'delete-doc',
    help: 'Delete the track (or the object in stage 1); undo brings it back' },
  { group: 'Tracks', keys: ['Ctrl+z'], action: 'undo', help: 'Undo the last edit or deletion' },
  { group: 'Tracks', keys: ['Ctrl+Shift+Z', 'Ctrl+y'], action: 'redo', help: 'Redo' },
  { group: 'Tracks', keys: ['l'], action: 'linear', help: 'Toggle linear interpolation' },
  { group: 'Tracks', keys: ['ArrowDown', 'j'], action: 'select-next', help: 'Select next track' },
  { group: 'Tracks', keys: ['ArrowUp', 'k'], action: 'select-prev',
    help: 'Select previous track' },
  { group: 'Tracks', keys: ['t'], action: 'tag', help: 'Edit the tag of the track' },
  { group: 'Tracks', keys: ['w'], action: 'next-hint',
    help: 'Where to click next: the frame the flow doubts most' },
  { group: 'Tracks', keys: ['Shift+W'], action: 'exit-hint',
    help: 'The frame where an EXIT is proposed (the point probably goes out of view)' },
  { group: 'Review', keys: ['s'], action: 'next-suspicious',
    help: 'Next suspicious frame (large change or jerk)' },
  { group: 'Review', keys: ['Shift+S'], action: 'prev-suspicious',
    help: 'Previous suspicious frame' },
  { group: 'View', keys: ['+', '='], action: 'zoom-in', help: 'Zoom in (also the wheel)' },
  { group: 'View', keys: ['-'], action: 'zoom-out', help: 'Zoom out' },
  { group: 'View', keys: ['0'], action: 'zoom-fit', help: 'Fit the frame to the window' },
  { group: 'View', keys: ['f'], action: 'follow', help: 'Centre on the track point' },
  { group: 'View', keys: ['m'], action: 'magnifier', help: 'Magnifier on / off' },
  { group: 'View', keys: ['1'], action: 'stage-objects', help: 'Stage 1: objects' },
  { group: 'View', keys: ['2'], action: 'stage-points', help: 'Stage 2: points' },
  { group: 'View', keys: ['?'], action: 'help', help: 'This help' },
  { group: 'View', keys: ['Escape'], action: 'escape', help: 'Close the help' },
];

/** The binding string of a keyboard event, e.g. "Shift+ArrowRight" or "n". */
export function bindingOf(event) {
  const printable = event.key.length === 1 && event.key !== ' ';
  let key = event.key;
  if (printable && !event.shiftKey) key = key.toLowerCase();
  const prefix = (event.ctrlKey || event.metaKey ? 'Ctrl+' : '')
    + (event.shiftKey && (!printable || /[a-z]/i.test(key)) ? 'Shift+' : '');
  return prefix + key;
}

/** The action bound to a keyboard event, or null. */
export function actionFor(event, table = SHORTCUTS) {
  const binding = bindingOf(event);
  return table.find((s) => s.keys.includes(binding))?.action ?? null;
}

/** Human-readable key names for the help overlay and docs/annotating.md. */
export function keyLabel(binding) {
  return binding.replace('ArrowRight', '→').replace('ArrowLeft', '←').replace('ArrowUp', '↑')
    .replace('ArrowDown', '↓').replace(/^ $/, 'Space')
    .replace(/^Ctrl\+([a-z])$/, (_, k) => `Ctrl+${k.toUpperCase()}`);
}
