// Small SVG charts: line series on linear or log axes, with labelled axes, ticks and a legend.
const NS = 'http://www.w3.org/2000/svg';

function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function text(parent, x, y, s, attrs) {
  const t = el('text', Object.assign({ x, y }, attrs || {}), parent);
  t.textContent = s;
  return t;
}

export function fmt(v) {
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(1).replace('e+', 'e');
  return String(Number(v.toPrecision(3)));
}

function linearTicks(lo, hi, n) {
  const span = hi - lo || 1;
  const step0 = Math.pow(10, Math.floor(Math.log10(span / n)));
  const step = [1, 2, 5, 10].map((m) => m * step0).find((s) => span / s <= n) || step0 * 10;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function logTicks(lo, hi) {
  const out = [];
  const a = Math.floor(Math.log10(lo)), b = Math.ceil(Math.log10(hi));
  const every = Math.max(1, Math.ceil((b - a) / 7));
  for (let e = a; e <= b; e += every) out.push(Math.pow(10, e));
  return out;
}

// series: [{name, color, points: [[x, y], ...], dash?, markers?}]
// opts: {title, xLabel, yLabel, logY, height, markerOnly}
export function lineChart(container, series, opts) {
  container.innerHTML = '';
  const W = container.clientWidth || 600, H = opts.height || 260;
  const svg = el('svg', { class: 'chart', viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-label': opts.title || '' }, container);
  svg.style.height = H + 'px';
  const m = { l: 64, r: 14, t: 40, b: 40 };
  const pw = W - m.l - m.r, ph = H - m.t - m.b;
  let pts = series.flatMap((s) => s.points);
  if (opts.logY) pts = pts.filter((p) => p[1] > 0);
  if (opts.title) text(svg, m.l, 14, opts.title, { class: 'title' });
  if (!pts.length) {
    text(svg, m.l + pw / 2, m.t + ph / 2, opts.empty || 'no data yet', { 'text-anchor': 'middle', class: 'muted' });
    return svg;
  }
  let x0 = Math.min(...pts.map((p) => p[0])), x1 = Math.max(...pts.map((p) => p[0]));
  if (x1 === x0) { x0 -= 0.5; x1 += 0.5; }
  let y0 = Math.min(...pts.map((p) => p[1])), y1 = Math.max(...pts.map((p) => p[1]));
  if (opts.logY) {
    y0 = Math.max(y0, y1 * 1e-14);
    if (y1 <= y0) y1 = y0 * 10;
  } else {
    if (opts.yZero) y0 = Math.min(0, y0);
    if (y1 === y0) { y1 = y0 + 1; }
    const pad = (y1 - y0) * 0.06; y1 += pad; if (!opts.yZero) y0 -= pad;
  }
  const sx = (x) => m.l + ((x - x0) / (x1 - x0)) * pw;
  const sy = opts.logY
    ? (y) => m.t + ph - ((Math.log10(Math.max(y, y0)) - Math.log10(y0)) / (Math.log10(y1) - Math.log10(y0))) * ph
    : (y) => m.t + ph - ((y - y0) / (y1 - y0)) * ph;
  const axis = el('g', { class: 'axis' }, svg);
  const yt = opts.logY ? logTicks(y0, y1) : linearTicks(y0, y1, 5);
  for (const v of yt) {
    if (v < y0 * 0.999 || v > y1 * 1.001) continue;
    el('line', { x1: m.l, x2: m.l + pw, y1: sy(v), y2: sy(v), class: 'gridline' }, axis);
    text(axis, m.l - 6, sy(v) + 4, fmt(v), { 'text-anchor': 'end' });
  }
  for (const v of linearTicks(x0, x1, 6)) {
    el('line', { x1: sx(v), x2: sx(v), y1: m.t + ph, y2: m.t + ph + 4 }, axis);
    text(axis, sx(v), m.t + ph + 16, fmt(v), { 'text-anchor': 'middle' });
  }
  el('path', { d: `M${m.l},${m.t}V${m.t + ph}H${m.l + pw}`, fill: 'none' }, axis);
  text(svg, m.l + pw / 2, H - 6, opts.xLabel || '', { 'text-anchor': 'middle' });
  text(svg, 12, m.t + ph / 2, opts.yLabel || '', { 'text-anchor': 'middle', transform: `rotate(-90 12 ${m.t + ph / 2})` });
  for (const s of series) {
    const p = opts.logY ? s.points.filter((q) => q[1] > 0) : s.points;
    if (!s.markers && p.length > 1) {
      const d = p.map((q, i) => (i ? 'L' : 'M') + sx(q[0]).toFixed(1) + ',' + sy(q[1]).toFixed(1)).join('');
      el('path', { d, fill: 'none', stroke: s.color, 'stroke-width': s.width || 1.6, 'stroke-dasharray': s.dash || '' }, svg);
    }
    if (s.markers || p.length === 1) {
      for (const q of p) el('circle', { cx: sx(q[0]), cy: sy(q[1]), r: 4, fill: q[2] || s.color, stroke: '#fff' }, svg);
    }
  }
  const named = series.filter((s) => s.name);
  let lx = m.l + pw - 6;
  const leg = el('g', {}, svg);
  for (const s of named.slice().reverse()) {
    const shown = !opts.logY || s.points.length === 0 || s.points.some((q) => q[1] > 0);
    const label = shown ? s.name : `${s.name}: 0 throughout (not on a log axis)`;
    const t = text(leg, lx, 31, label, { 'text-anchor': 'end' });
    const w = t.getComputedTextLength ? t.getComputedTextLength() : label.length * 6;
    el('rect', { x: lx - w - 16, y: 23, width: 12, height: 8, fill: s.color }, leg);
    lx -= w + 28;
  }
  return svg;
}
