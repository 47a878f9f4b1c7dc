// Equal-angle, lower-hemisphere stereonet (SVG) of the joint sets against the slope faces,
// with Markland's envelopes: the friction circle, the planar-sliding zone (dip vectors
// steeper than friction, daylighting in the face, within the lateral limit) and the wedge
// zone (intersection lines doing the same, no lateral limit).
const NS = 'http://www.w3.org/2000/svg';
const R = 170, C = 200, D2R = Math.PI / 180;

function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  parent.appendChild(e);
  return e;
}

// Screen point of a line of trend t and plunge p (degrees).
function project(t, p) {
  const r = R * Math.tan(((90 - p) / 2) * D2R);
  return [C + r * Math.sin(t * D2R), C - r * Math.cos(t * D2R)];
}

// The great circle of a plane (dip, dip direction) as an SVG path.
function greatCircle(dip, dir) {
  const s = [Math.sin((dir - 90) * D2R), Math.cos((dir - 90) * D2R), 0];
  const d = [Math.sin(dir * D2R) * Math.cos(dip * D2R), Math.cos(dir * D2R) * Math.cos(dip * D2R), -Math.sin(dip * D2R)];
  const pts = [];
  for (let b = 0; b <= 180; b += 3) {
    const v = [0, 1, 2].map((k) => Math.cos(b * D2R) * s[k] + Math.sin(b * D2R) * d[k]);
    const plunge = Math.asin(Math.min(1, Math.max(-1, -v[2]))) / D2R;
    const trend = Math.atan2(v[0], v[1]) / D2R;
    pts.push(project(trend, Math.max(0, plunge)));
  }
  return 'M' + pts.map((p) => p.map((x) => x.toFixed(1)).join(',')).join('L');
}

// Plunge of the face's apparent dip in direction t (degrees).
function apparentDip(face, t) {
  const c = Math.cos((t - face.dip_direction_deg) * D2R);
  return c <= 0 ? 0 : Math.atan(Math.tan(face.dip_deg * D2R) * c) / D2R;
}

// The zone between the friction circle and the face's great circle, trends dir ± half.
function zone(face, phi, half) {
  const outer = [], inner = [];
  for (let k = -half; k <= half; k += 2) {
    const t = face.dip_direction_deg + k;
    const ad = apparentDip(face, t);
    if (ad <= phi) continue;
    outer.push(project(t, phi));
    inner.push(project(t, ad));
  }
  if (!outer.length) return null;
  const pts = outer.concat(inner.reverse());
  return 'M' + pts.map((p) => p.map((x) => x.toFixed(1)).join(',')).join('L') + 'Z';
}

// Trend and plunge of the intersection of two planes (the downward line), or null.
function intersection(a, b) {
  const n = (p) => [Math.sin(p.dip_direction_deg * D2R) * Math.sin(p.dip_deg * D2R), Math.cos(p.dip_direction_deg * D2R) * Math.sin(p.dip_deg * D2R), Math.cos(p.dip_deg * D2R)];
  const u = n(a), v = n(b);
  let w = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
  const len = Math.hypot(...w);
  if (len < 1e-9) return null;
  w = w.map((x) => x / len);
  if (w[2] > 0) w = w.map((x) => -x);
  return [Math.atan2(w[0], w[1]) / D2R, Math.asin(-w[2]) / D2R];
}

const COLOURS = ['#1f77b4', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#17becf', '#bcbd22'];

export function stereonet(container, kin) {
  container.innerHTML = '';
  const svg = document.createElementNS(NS, 'svg');
  svg.setAttribute('viewBox', '0 0 560 400');
  svg.setAttribute('role', 'img');
  svg.setAttribute('aria-label', 'stereonet');
  container.appendChild(svg);
  const faces = (kin.faces || []).filter((f) => f.dip_deg > 0);
  const planes = kin.planes || [];
  const phi = planes.length ? Math.min(...planes.map((p) => p.friction_deg)) : 30;
  const lateral = (kin.lateral_limits_deg && kin.lateral_limits_deg.planar) || 20;
  el('circle', { cx: C, cy: C, r: R, fill: '#fff', stroke: '#44505c', 'stroke-width': 1.2 }, svg);
  for (const f of faces) {
    const w = zone(f, phi, 90), p = zone(f, phi, lateral);
    if (w) el('path', { d: w, fill: '#fde0c5', stroke: 'none' }, svg);
    if (p) el('path', { d: p, fill: '#f4a582', stroke: 'none', opacity: 0.8 }, svg);
  }
  el('circle', { cx: C, cy: C, r: R * Math.tan(((90 - phi) / 2) * D2R), fill: 'none', stroke: '#c62828', 'stroke-dasharray': '5 4' }, svg);
  for (const f of faces) el('path', { d: greatCircle(f.dip_deg, f.dip_direction_deg), fill: 'none', stroke: '#5d4037', 'stroke-width': 2.4 }, svg);
  planes.forEach((p, i) => {
    const col = COLOURS[i % COLOURS.length];
    el('path', { d: greatCircle(p.dip_deg, p.dip_direction_deg), fill: 'none', stroke: col, 'stroke-width': 1.6 }, svg);
    const [x, y] = project(p.dip_direction_deg, p.dip_deg);
    el('circle', { cx: x, cy: y, r: 3.5, fill: col }, svg);
  });
  for (let i = 0; i < planes.length; i++) for (let j = i + 1; j < planes.length; j++) {
    const l = intersection(planes[i], planes[j]);
    if (!l) continue;
    const [x, y] = project(l[0], l[1]);
    el('path', { d: `M${x - 4},${y - 4}L${x + 4},${y + 4}M${x - 4},${y + 4}L${x + 4},${y - 4}`, stroke: '#111', 'stroke-width': 1.6 }, svg);
  }
  for (const [t, s] of [[0, 'N'], [90, 'E'], [180, 'S'], [270, 'W']]) {
    const [x, y] = project(t, -8);
    const tx = el('text', { x, y: y + 4, 'text-anchor': 'middle', 'font-size': 12, 'font-weight': 600 }, svg);
    tx.textContent = s;
  }
  el('path', { d: `M${C - 5},${C}H${C + 5}M${C},${C - 5}V${C + 5}`, stroke: '#44505c' }, svg);
  // Legend.
  const rows = [['#5d4037', 'slope face', 'line'], ['#c62828', `friction circle φ = ${phi.toFixed(0)}°`, 'dash'],
    ['#f4a582', `planar zone (±${lateral.toFixed(0)}°)`, 'box'], ['#fde0c5', 'wedge zone', 'box'], ['#111', 'intersection', 'x']]
    .concat(planes.map((p, i) => [COLOURS[i % COLOURS.length], `${p.joint}: ${p.dip_deg.toFixed(0)}/${p.dip_direction_deg.toFixed(0).padStart(3, '0')}`, 'line']));
  rows.forEach(([col, label, kind], i) => {
    const y = 30 + i * 20, x = 395;
    if (kind === 'box') el('rect', { x, y: y - 8, width: 18, height: 10, fill: col }, svg);
    else if (kind === 'x') el('path', { d: `M${x + 5},${y - 8}l8,8m0,-8l-8,8`, stroke: col, 'stroke-width': 1.6 }, svg);
    else el('line', { x1: x, x2: x + 18, y1: y - 3, y2: y - 3, stroke: col, 'stroke-width': 2, 'stroke-dasharray': kind === 'dash' ? '5 3' : '' }, svg);
    const t = el('text', { x: x + 24, y, 'font-size': 11 }, svg);
    t.textContent = label;
  });
  const foot = el('text', { x: 395, y: 30 + rows.length * 20 + 6, 'font-size': 10, fill: '#6b7785' }, svg);
  foot.textContent = 'equal angle, lower hemisphere';
  return svg;
}
