// Drawing of overlays on the frame canvas: tracks, keyframes, boxes. Context transform is
// CSS pixels; `map(x, y)` turns image points into canvas points.

const KIND_SHAPE = { ENTER: 'triangle', MOVE: 'square', EXIT: 'cross' };

export function drawTrack(ctx, map, track, t, { selected, tail = 15, dashed = false }) {
  const { points, keyframes, color } = track;
  ctx.save();
  ctx.lineJoin = 'round';
  ctx.lineCap = 'round';
  if (dashed) ctx.setLineDash([5, 4]);
  const from = selected ? 0 : Math.max(0, t - tail);
  const to = selected ? points.length - 1 : Math.min(points.length - 1, t + tail);
  // The dense track: one polyline per visible stretch.
  ctx.strokeStyle = color;
  ctx.globalAlpha = selected ? 0.85 : 0.45;
  ctx.lineWidth = selected ? 1.6 : 1.2;
  let drawing = false;
  ctx.beginPath();
  for (let f = from; f <= to; f += 1) {
    const p = points[f];
    if (!p) { drawing = false; continue; }
    const c = map(p[0], p[1]);
    if (drawing) ctx.lineTo(c.x, c.y); else ctx.moveTo(c.x, c.y);
    drawing = true;
  }
  ctx.stroke();
  // Assisted frames as small dots (selected track only), keyframes as shapes.
  if (selected && !dashed) {
    ctx.globalAlpha = 0.7;
    ctx.fillStyle = color;
    for (let f = from; f <= to; f += 1) {
      const p = points[f];
      if (!p) continue;
      const c = map(p[0], p[1]);
      ctx.fillRect(c.x - 1, c.y - 1, 2, 2);
    }
  }
  ctx.globalAlpha = selected ? 1 : 0.6;
  for (const kf of keyframes) {
    if (kf.t < from || kf.t > to) continue;
    const c = map(kf.x, kf.y);
    shape(ctx, KIND_SHAPE[kf.kind], c.x, c.y, kf.t === t ? 6 : 4, color);
  }
  ctx.restore();
  drawCurrent(ctx, map, track, t, { selected, dashed });
}

function drawCurrent(ctx, map, track, t, { selected, dashed }) {
  const p = track.points[t];
  const isKey = track.keyframes.some((kf) => kf.t === t);
  ctx.save();
  if (!p) {
    const last = lastVisible(track.points, t);
    if (last && selected) {
      const c = map(last[0], last[1]);
      ctx.globalAlpha = 0.7;
      ctx.strokeStyle = '#9aa3ad';
      ctx.setLineDash([3, 3]);
      ctx.beginPath();
      ctx.arc(c.x, c.y, 10, 0, Math.PI * 2);
      ctx.stroke();
      label(ctx, c.x + 13, c.y - 10, 'occluded', '#9aa3ad');
    }
    ctx.restore();
    return;
  }
  const c = map(p[0], p[1]);
  const r = selected ? 11 : 7;
  ctx.strokeStyle = '#000';
  ctx.lineWidth = 3.5;
  ring(ctx, c.x, c.y, r);
  ctx.strokeStyle = track.color;
  ctx.lineWidth = 1.8;
  if (!isKey || dashed) ctx.setLineDash([4, 3]);
  ring(ctx, c.x, c.y, r);
  ctx.setLineDash([]);
  // Crosshair ticks outside the ring leave the point itself visible.
  ctx.beginPath();
  for (const [dx, dy] of [[1, 0], [-1, 0], [0, 1], [0, -1]]) {
    ctx.moveTo(c.x + dx * (r + 2), c.y + dy * (r + 2));
    ctx.lineTo(c.x + dx * (r + 7), c.y + dy * (r + 7));
  }
  ctx.stroke();
  ctx.fillStyle = track.color;
  ctx.fillRect(c.x - 0.75, c.y - 0.75, 1.5, 1.5);
  if (selected && track.label) label(ctx, c.x + r + 8, c.y - r, track.label, track.color);
  ctx.restore();
}

function lastVisible(points, t) {
  for (let f = Math.min(t, points.length - 1); f >= 0; f -= 1) if (points[f]) return points[f];
  return null;
}

function ring(ctx, x, y, r) {
  ctx.beginPath();
  ctx.arc(x, y, r, 0, Math.PI * 2);
  ctx.stroke();
}

export function shape(ctx, kind, x, y, s, color) {
  ctx.save();
  ctx.fillStyle = color;
  ctx.strokeStyle = '#000';
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  if (kind === 'triangle') {
    ctx.moveTo(x, y - s * 1.2); ctx.lineTo(x + s, y + s * 0.8); ctx.lineTo(x - s, y + s * 0.8);
    ctx.closePath();
  } else if (kind === 'square') {
    ctx.rect(x - s * 0.8, y - s * 0.8, s * 1.6, s * 1.6);
  } else {
    ctx.lineWidth = 4;
    ctx.moveTo(x - s, y - s); ctx.lineTo(x + s, y + s); ctx.moveTo(x + s, y - s); ctx.lineTo(x - s, y + s);
    ctx.stroke();
    ctx.strokeStyle = color;
    ctx.lineWidth = 2;
  }
  if (kind === 'cross') ctx.stroke();
  else { ctx.fill(); ctx.stroke(); }
  ctx.restore();
}

export function label(ctx, x, y, text, color) {
  ctx.save();
  ctx.font = '12px system-ui, sans-serif';
  const w = ctx.measureText(text).width;
  ctx.fillStyle = '#000b';
  ctx.fillRect(x - 3, y - 12, w + 6, 16);
  ctx.fillStyle = color;
  ctx.fillText(text, x, y);
  ctx.restore();
}

export function drawBox(ctx, map, object, { selected }) {
  const [x0, y0, x1, y1] = object.box.box;
  const a = map(x0, y0);
  const b = map(x1, y1);
  ctx.save();
  ctx.strokeStyle = object.color;
  ctx.lineWidth = selected ? 2 : 1.3;
  if (!object.box.drawn) ctx.setLineDash([6, 4]);
  ctx.globalAlpha = selected ? 1 : 0.7;
  ctx.strokeRect(a.x, a.y, b.x - a.x, b.y - a.y);
  ctx.setLineDash([]);
  if (selected && object.box.drawn) {
    ctx.fillStyle = object.color;
    for (const [hx, hy] of [[a.x, a.y], [b.x, a.y], [a.x, b.y], [b.x, b.y]]) {
      ctx.fillRect(hx - 4, hy - 4, 8, 8);
    }
  }
  const tag = object.box.drawn ? object.label : `${object.label} (interpolated)`;
  label(ctx, a.x + 4, a.y - 4 < 14 ? a.y + 16 : a.y - 4, tag, object.color);
  ctx.restore();
}
