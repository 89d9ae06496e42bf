// The gaze overlay of the frame: a ring at the current gaze point (a dot inside during a
// fixation), a fading trail of the frames before, an arrow at the edge when the gaze is off
// the frame, a badge when there is no gaze.

const TRAIL = 8; // frames of trail behind the current point

/** Draw the gaze of position `p` (normalised, bottom-left origin) over the whole canvas. */
export function drawGaze(canvas, gaze, p, inFixation) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth;
  const h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const { x: gx, y: gy } = gaze;
  // Bottom-left origin (Pupil's normalised coordinates).
  const at = (i) => (gx[i] === null || gy[i] === null ? null : [gx[i] * w, (1 - gy[i]) * h]);

  let prev = null;
  for (let k = TRAIL; k >= 0; k--) {
    const pt = p - k >= 0 ? at(p - k) : null;
    if (pt && prev) {
      ctx.strokeStyle = `rgba(255, 210, 31, ${0.5 * (1 - k / (TRAIL + 1))})`;
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(prev[0], prev[1]);
      ctx.lineTo(pt[0], pt[1]);
      ctx.stroke();
    }
    if (pt && k > 0) {
      ctx.fillStyle = `rgba(255, 210, 31, ${0.7 * (1 - k / (TRAIL + 1))})`;
      ctx.beginPath();
      ctx.arc(pt[0], pt[1], 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
    prev = pt;
  }

  const pt = at(p);
  const inside = pt && pt[0] >= 0 && pt[0] <= w && pt[1] >= 0 && pt[1] <= h;
  if (pt && !inside) {
    // Off the frame (the eye camera sees beyond the world camera): an arrow at the edge.
    const m = 14;
    const cx = Math.min(w - m, Math.max(m, pt[0]));
    const cy = Math.min(h - m, Math.max(m, pt[1]));
    const angle = Math.atan2(pt[1] - cy, pt[0] - cx);
    ctx.save();
    ctx.translate(cx, cy);
    ctx.rotate(angle);
    ctx.beginPath();
    ctx.moveTo(10, 0);
    ctx.lineTo(-6, -8);
    ctx.lineTo(-6, 8);
    ctx.closePath();
    ctx.fillStyle = "#ffd21f";
    ctx.strokeStyle = "rgba(0, 0, 0, 0.65)";
    ctx.lineWidth = 2;
    ctx.stroke();
    ctx.fill();
    ctx.restore();
    badge(ctx, "gaze off frame");
  } else if (pt) {
    const r = Math.max(9, 0.028 * w);
    ctx.lineWidth = 5;
    ctx.strokeStyle = "rgba(0, 0, 0, 0.65)";
    ctx.beginPath();
    ctx.arc(pt[0], pt[1], r, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = "#ffd21f";
    ctx.stroke();
    if (inFixation) {
      ctx.fillStyle = "#ffd21f";
      ctx.beginPath();
      ctx.arc(pt[0], pt[1], 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
  } else {
    badge(ctx, "no gaze");
  }
}

function badge(ctx, text) {
  ctx.font = "600 13px system-ui, sans-serif";
  ctx.fillStyle = "rgba(0, 0, 0, 0.6)";
  ctx.fillRect(8, 8, ctx.measureText(text).width + 16, 22);
  ctx.fillStyle = "#ffd21f";
  ctx.textBaseline = "middle";
  ctx.fillText(text, 16, 19);
}
