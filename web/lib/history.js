// Undo and redo for the open video: a list of steps and a cursor. A step is an edit of one
// doc ({type: 'edit', kind, key, before, after}: its editable fields either side) or a
// deletion ({type: 'delete', kind, key, ...}). Undoing never rewrites what was saved: the
// workspace applies the other side as a new edit (a new revision) or restores the deletion.

export class History {
  constructor(limit = 200) {
    this.limit = limit;
    this.steps = [];
    this.cursor = 0; // steps[0..cursor) are done; steps[cursor..] can be redone
  }

  /** Record a step just taken; it drops whatever could have been redone. */
  push(step) {
    this.steps.splice(this.cursor, Infinity, step);
    if (this.steps.length > this.limit) this.steps.shift();
    this.cursor = this.steps.length;
  }

  canUndo() { return this.cursor > 0; }

  canRedo() { return this.cursor < this.steps.length; }

  /** The step to undo (the cursor moves back), or null. */
  undo() { return this.canUndo() ? this.steps[--this.cursor] : null; }

  /** The step to redo (the cursor moves on), or null. */
  redo() { return this.canRedo() ? this.steps[this.cursor++] : null; }

  clear() { this.steps = []; this.cursor = 0; }
}
