// slopedem's browser view: the job list and submit form (/), one job (/jobs/{id}). It uses
// only the public /v1 API, with the bearer token kept in sessionStorage when the service
// asks for one.
import { lineChart, fmt } from './charts.js';
import { stereonet } from './stereonet.js';

const TOKEN_KEY = 'slopedem.token';
const $ = (sel, root) => (root || document).querySelector(sel);
const esc = (s) => String(s ?? '').replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
const STATUSES = ['queued', 'running', 'done', 'failed', 'cancelled'];

// ---- API access -------------------------------------------------------------------------
function askToken() {
  return new Promise((resolve) => {
    const dlg = $('#token-dialog');
    $('#token-input').value = sessionStorage.getItem(TOKEN_KEY) || '';
    dlg.onclose = () => {
      if (dlg.returnValue === 'save') sessionStorage.setItem(TOKEN_KEY, $('#token-input').value.trim());
      resolve(dlg.returnValue === 'save');
    };
    dlg.showModal();
  });
}

export async function api(path, init) {
  for (let attempt = 0; attempt < 3; attempt++) {
    const headers = Object.assign({}, (init && init.headers) || {});
    const token = sessionStorage.getItem(TOKEN_KEY);
    if (token) headers.Authorization = 'Bearer ' + token;
    const r = await fetch(path, Object.assign({}, init || {}, { headers }));
    if (r.status !== 401) return r;
    if (!(await askToken())) return r;
  }
  return fetch(path, init);
}

async function json(path, init) {
  const r = await api(path, init);
  const body = await r.json().catch(() => null);
  return { status: r.status, ok: r.ok, body, headers: r.headers };
}

function errorHtml(e) {
  const err = (e && e.error) || {};
  const path = err.path === null || err.path === undefined ? '' : `<div>at <code class="error-path">${esc(err.path === '' ? '(document root)' : err.path)}</code></div>`;
  return `<div class="error"><b>${esc(err.code || 'error')}</b>: ${esc(err.message || 'request failed')}${path}</div>`;
}

const time = (s) => (s ? new Date(s).toLocaleString(undefined, { dateStyle: 'short', timeStyle: 'medium' }) : '—');

function progressText(j) {
  const p = j.progress || {};
  let s = `step ${p.step ?? 0}, t = ${fmt(p.time ?? 0)} s`;
  if (p.trial) s += `, trial ${p.trial}`;
  if (p.bracket) s += `, FoS ∈ [${p.bracket[0].toFixed(3)}, ${p.bracket[1].toFixed(3)}]`;
  return s;
}

// ---- the home page: job list and submit form --------------------------------------------
const home = { filter: '', pages: 1, timer: null };

async function renderHome() {
  $('#app').innerHTML = `
  <div class="grid2">
    <section class="card"><h2>Submit a scene</h2>
      <div class="drop" id="drop">Drop a scene file (.json) here, or <label><a href="#" id="pick">choose a file</a><input type="file" id="file" accept=".json,application/json" class="hidden-input"></label></div>
      <div class="row" style="margin-top:10px"><span class="muted">or an example:</span>
        <select id="example"><option value="">—</option></select>
        <button class="primary" id="submit-example" type="button">Submit example</button></div>
      <div id="submit-result"></div>
    </section>
    <section class="card"><h2>About</h2>
      <p>Each job is one scene document (contract v1.1): explicit blocks or the slope form. The list refreshes every two seconds while jobs run. Open a job for its energy history, sliding blocks, the 3D view and the kinematic check.</p>
      <p class="muted">API: <a href="/openapi.yaml">openapi.yaml</a></p>
    </section>
  </div>
  <section class="card"><div class="row" style="justify-content:space-between"><h2>Jobs</h2>
    <label>Status <select id="status-filter"><option value="">all</option>${STATUSES.map((s) => `<option>${s}</option>`).join('')}</select></label></div>
    <table id="jobs"><thead><tr><th>Status</th><th>Label</th><th>Outcome</th><th>Progress</th><th>Created</th><th>Finished</th><th></th></tr></thead><tbody></tbody></table>
    <div class="row" style="margin-top:8px"><button id="more" type="button" hidden>More jobs</button><span id="list-note" class="muted"></span></div>
  </section>`;
  const ex = await json('/examples');
  for (const name of (ex.body && ex.body.examples) || []) $('#example').insertAdjacentHTML('beforeend', `<option>${esc(name)}</option>`);
  $('#status-filter').value = home.filter;
  $('#status-filter').onchange = (e) => { home.filter = e.target.value; home.pages = 1; refreshJobs(); };
  $('#more').onclick = () => { home.pages++; refreshJobs(); };
  $('#pick').onclick = (e) => { e.preventDefault(); $('#file').click(); };
  $('#file').onchange = (e) => e.target.files[0] && submitFile(e.target.files[0]);
  const drop = $('#drop');
  drop.ondragover = (e) => { e.preventDefault(); drop.classList.add('over'); };
  drop.ondragleave = () => drop.classList.remove('over');
  drop.ondrop = (e) => { e.preventDefault(); drop.classList.remove('over'); if (e.dataTransfer.files[0]) submitFile(e.dataTransfer.files[0]); };
  $('#submit-example').onclick = async () => {
    const name = $('#example').value;
    if (!name) return;
    const r = await fetch('/examples/' + encodeURIComponent(name));
    submitText(await r.text(), name);
  };
  await refreshJobs();
}

async function submitFile(file) { submitText(await file.text(), file.name); }

async function submitText(text, name) {
  const out = $('#submit-result');
  out.innerHTML = `<p class="muted">Submitting ${esc(name)}…</p>`;
  const r = await json('/v1/jobs', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: text });
  if (r.ok) {
    out.innerHTML = `<div class="ok">Submitted ${esc(name)}: <a href="/jobs/${r.body.id}">job ${esc(r.body.id)}</a></div>`;
    refreshJobs();
  } else {
    out.innerHTML = `<p class="muted">${esc(name)} was rejected (HTTP ${r.status}).</p>` + errorHtml(r.body);
  }
}

async function refreshJobs() {
  clearTimeout(home.timer);
  const rows = [];
  let cursor = null, more = false;
  for (let page = 0; page < home.pages; page++) {
    const q = new URLSearchParams({ limit: '50' });
    if (home.filter) q.set('status', home.filter);
    if (cursor) q.set('cursor', cursor);
    const r = await json('/v1/jobs?' + q);
    if (!r.ok) { $('#list-note').innerHTML = errorHtml(r.body); return; }
    rows.push(...r.body.jobs);
    cursor = r.body.next_cursor;
    more = !!cursor;
    if (!cursor) break;
  }
  const tbody = $('#jobs tbody');
  if (!tbody) return;
  tbody.innerHTML = rows.map((j) => `<tr data-id="${j.id}">
    <td><span class="badge ${j.status}">${j.status}</span></td>
    <td class="label" title="${esc(j.label)}"><a href="/jobs/${j.id}">${esc(j.label || j.id)}</a></td>
    <td class="outcome-${esc(j.outcome)}">${esc(j.outcome || '—')}</td>
    <td class="progress">${j.status === 'queued' ? '—' : esc(progressText(j))}</td>
    <td>${time(j.created_at)}</td><td>${time(j.finished_at)}</td>
    <td>${j.status === 'queued' || j.status === 'running' ? `<button class="cancel" data-id="${j.id}" type="button">Cancel</button>` : ''}</td></tr>`).join('')
    || '<tr><td colspan="7" class="muted">No jobs yet.</td></tr>';
  for (const b of tbody.querySelectorAll('button.cancel')) b.onclick = async () => { b.disabled = true; await api(`/v1/jobs/${b.dataset.id}/cancel`, { method: 'POST' }); refreshJobs(); };
  $('#more').hidden = !more;
  $('#list-note').textContent = `${rows.length} job(s) shown`;
  if (rows.some((j) => j.status === 'queued' || j.status === 'running')) home.timer = setTimeout(refreshJobs, 2000);
}

// ---- the job page --------------------------------------------------------------------------
const TRIAL_COLOURS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];

async function energySeries(id, trial) {
  const records = [];
  let from = 0;
  for (let guard = 0; guard < 200; guard++) {
    const r = await json(`/v1/jobs/${id}/energy?trial=${trial}&from_step=${from}&limit=100000`);
    if (!r.ok) break;
    records.push(...r.body.records);
    if (r.body.next_from_step === null || r.body.records.length === 0) break;
    from = r.body.next_from_step;
  }
  return records;
}

function download(name, blob) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

async function renderJob(id) {
  const r = await json(`/v1/jobs/${id}`);
  if (!r.ok) { $('#app').innerHTML = errorHtml(r.body); return; }
  const job = r.body;
  $('#app').innerHTML = `
  <section class="card"><div class="row" style="justify-content:space-between">
    <div><h2 style="margin:0">${esc(job.label || job.id)} <span class="badge ${job.status}">${job.status}</span>
      <span class="outcome-${esc(job.outcome)}">${esc(job.outcome || '')}</span></h2>
      <div class="muted" id="job-line"></div></div>
    <div class="row"><a href="/">← all jobs</a>
      <button id="dl-result" type="button">Result JSON</button><button id="dl-energy" type="button">Energy CSV</button>
      ${job.status === 'queued' || job.status === 'running' ? '<button id="cancel" type="button">Cancel</button>' : ''}</div></div>
    <div id="job-error"></div></section>
  <div class="grid2">
    <section class="card"><div id="energy-chart"></div></section>
    <section class="card"><div id="slides-chart"></div></section>
  </div>
  <section class="card" id="fos-card" hidden><div class="grid2"><div id="fos-chart"></div><div id="fos-table"></div></div></section>
  <section class="card"><div class="row" style="justify-content:space-between"><h2>Blocks in 3D</h2>
    <div class="row"><label>Colour by <select id="colour-mode"><option value="slide">slide flag</option><option value="disp">displacement magnitude</option></select></label>
    <span id="frames-box" hidden><label>Step <input id="step-slider" type="range" min="0" max="0" value="0"></label> <span id="step-label"></span></span></div></div>
    <div class="grid3d"><div id="view3d"><div class="hud" id="hud">loading geometry…</div></div>
      <div><h2>Picked block</h2><div id="pick-info" class="muted">Click a block in the view.</div><div id="pick-history"></div></div></div>
  </section>
  <div class="grid2" id="kin-row" hidden>
    <section class="card"><h2>Kinematics and limit equilibrium</h2><div id="kin-table"></div></section>
    <section class="card stereo"><h2>Stereonet: joint sets against the slope face</h2><div id="stereonet"></div></section>
  </div>
  <section class="card" id="warn-card" hidden><h2>Warnings</h2><ul class="warnings" id="warnings"></ul></section>`;
  $('#job-line').textContent = `job ${job.id} · created ${time(job.created_at)} · finished ${time(job.finished_at)} · ${progressText(job)}`;
  if (job.error) $('#job-error').innerHTML = `<div class="error">${esc(job.error)}</div>`;
  if ($('#cancel')) $('#cancel').onclick = async () => { await api(`/v1/jobs/${id}/cancel`, { method: 'POST' }); renderJob(id); };
  $('#dl-result').disabled = job.status !== 'done';
  $('#dl-result').onclick = async () => { const x = await api(`/v1/jobs/${id}/result`); download(`${id}-result.json`, await x.blob()); };
  $('#dl-energy').onclick = async () => { const x = await api(`/v1/jobs/${id}/energy?format=csv`); download(`${id}-energy.csv`, await x.blob()); };
  const result = job.status === 'done' ? (await json(`/v1/jobs/${id}/summary`)).body : null;
  const [view] = await Promise.all([draw3d(id, job), drawCharts(id, job, result)]);
  if (result) drawKinematics(result);
  if (job.status === 'queued' || job.status === 'running') setTimeout(() => follow(id, job.status, view), 2000);
  return view;
}

// While a job runs: its line and charts refresh, the 3D view is drawn once the geometry
// exists; the whole page is drawn again when the status changes.
async function follow(id, status, view) {
  if (location.pathname !== `/jobs/${id}`) return;
  const r = await json(`/v1/jobs/${id}`);
  if (!r.ok) return;
  if (r.body.status !== status) { renderJob(id); return; }
  $('#job-line').textContent = `job ${id} · created ${time(r.body.created_at)} · ${progressText(r.body)}`;
  await drawCharts(id, r.body, null);
  if (!view) view = await draw3d(id, r.body);
  setTimeout(() => follow(id, status, view), 2000);
}

async function drawCharts(id, job, result) {
  const fos = result && result.fos;
  const trials = fos ? fos.trials.map((t, i) => ({ index: i + 1, ...t })) : [];
  const series = [], slides = [];
  if (fos) {
    // Many trials: the bracket's two sides (the most reduced stable trial and the shown
    // failed one) and the most reduced trial of all.
    const stable = trials.filter((t) => t.verdict === 'stable').sort((a, b) => b.factor - a.factor)[0];
    const top = trials.slice().sort((a, b) => b.factor - a.factor)[0];
    const keep = new Set([fos.shown_trial, stable && stable.index, top && top.index]);
    const picks = trials.length <= 6 ? trials : trials.filter((t) => keep.has(t.index));
    const records = await Promise.all(picks.map((t) => energySeries(id, t.index)));
    picks.forEach((t, k) => {
      const col = TRIAL_COLOURS[k % TRIAL_COLOURS.length];
      series.push({ name: `F=${t.factor.toFixed(3)} ${t.verdict}`, color: col, points: records[k].map((r) => [r.time, r.kinetic]) });
      series.push({ color: col, dash: '4 3', points: records[k].map((r) => [r.time, r.kinetic_nonsliding]) });
      slides.push({ name: `F=${t.factor.toFixed(3)}`, color: col, points: records[k].map((r) => [r.time, r.sliding_blocks]) });
    });
  } else {
    const records = await energySeries(id, 0);
    series.push({ name: 'Ek', color: '#1f77b4', points: records.map((r) => [r.time, r.kinetic]) });
    series.push({ name: "E'k (non-sliding)", color: '#ff7f0e', dash: '5 3', points: records.map((r) => [r.time, r.kinetic_nonsliding]) });
    slides.push({ name: 'sliding blocks', color: '#d62728', points: records.map((r) => [r.time, r.sliding_blocks]) });
  }
  lineChart($('#energy-chart'), series, { title: fos ? "Kinetic energy per trial: solid Ek, dashed E'k (non-sliding)" : "Kinetic energy Ek and non-sliding E'k", xLabel: 'time (s)', yLabel: 'kinetic energy (J, log)', logY: true });
  lineChart($('#slides-chart'), slides, { title: 'Blocks flagged sliding', xLabel: 'time (s)', yLabel: 'sliding blocks', yZero: true });
  if (fos) {
    $('#fos-card').hidden = false;
    const pts = trials.map((t) => [t.index, t.factor, t.verdict === 'stable' ? '#2e7d32' : '#c62828']);
    const span = [0.5, trials.length + 0.5];
    lineChart($('#fos-chart'), [{ name: 'stable', color: '#2e7d32', points: [] }, { name: 'failed', color: '#c62828', points: [] },
      { name: `FoS ${fos.factor.toFixed(3)}`, color: '#555', dash: '6 4', points: span.map((x) => [x, fos.factor]) },
      { color: '#555', markers: true, points: pts }],
      { title: `Strength-reduction trials: FoS = ${fos.factor.toFixed(3)} (bracket ${fos.bracket.map((b) => b.toFixed(3)).join('–')})`, xLabel: 'trial', yLabel: 'strength reduction factor F' });
    $('#fos-table').innerHTML = `<table><thead><tr><th>Trial</th><th>F</th><th>Verdict</th><th>Steps</th><th>max |u| (m)</th></tr></thead><tbody>${trials.map((t) => `<tr><td>${t.index}${t.index === fos.shown_trial ? ' ★' : ''}</td><td class="num">${t.factor.toFixed(4)}</td><td class="outcome-${t.verdict}">${t.verdict}</td><td class="num">${t.steps}</td><td class="num">${fmt(t.max_displacement)}</td></tr>`).join('')}</tbody></table><p class="muted">★ the trial whose blocks the 3D view shows</p>`;
  }
}

function drawKinematics(result) {
  const warnings = (result.diagnostics && result.diagnostics.warnings) || [];
  if (warnings.length) { $('#warn-card').hidden = false; $('#warnings').innerHTML = warnings.map((w) => `<li>${esc(w)}</li>`).join(''); }
  const kin = result.kinematics;
  if (!kin) return;
  $('#kin-row').hidden = false;
  const min = kin.summary && kin.summary.min_factor;
  const bodies = (kin.blocks || []).slice(0, 12);
  $('#kin-table').innerHTML = `<p>${min ? `Lowest limit-equilibrium factor <b>${min.factor.toFixed(3)}</b> (${esc(min.mode)} of ${esc(min.blocks.join(', '))})` : 'No removable body.'}
    ${result.fos ? ` · strength reduction <b>${result.fos.factor.toFixed(3)}</b>` : ''}</p>
    <p class="muted">Markland: planar on ${esc((kin.possible.planar || []).join(', ') || 'none')} · wedge on ${esc((kin.possible.wedge || []).map((w) => w.join('×')).join(', ') || 'none')} · toppling on ${esc((kin.possible.toppling || []).join(', ') || 'none')}</p>
    <table><thead><tr><th>Mode</th><th>Blocks</th><th>FoS</th><th>FoS (φ only)</th><th>Volume (m³)</th><th>Trend/plunge (°)</th></tr></thead><tbody>
    ${bodies.map((b) => `<tr><td>${esc(b.mode)}</td><td>${esc(b.blocks.slice(0, 4).join(', '))}${b.blocks.length > 4 ? '…' : ''}</td><td class="num">${b.factor.toFixed(3)}</td><td class="num">${b.friction_only_factor == null ? '—' : b.friction_only_factor.toFixed(3)}</td><td class="num">${fmt(b.volume)}</td><td class="num">${b.direction.trend_deg.toFixed(0)}/${b.direction.plunge_deg.toFixed(0)}</td></tr>`).join('')}</tbody></table>`;
  stereonet($('#stereonet'), kin);
}

async function poses(id, count) {
  const r = await api(`/v1/jobs/${id}/blocks?format=f32`);
  if (!r.ok) return null;
  const p = new Float32Array(await r.arrayBuffer());
  return p.length === count * 10 ? p : null;
}

async function draw3d(id, job) {
  const t0 = performance.now();
  const g = await json(`/v1/jobs/${id}/geometry`);
  const hud = $('#hud');
  if (!g.ok) { hud.textContent = g.status === 409 ? 'geometry available once set-up is done' : 'no geometry'; return null; }
  const fetched = performance.now();
  const { SlopeView } = await import('./view3d.js');
  const view = new SlopeView($('#view3d'), g.body);
  window.slopedemView = view;
  const built = performance.now();
  const n = g.body.blocks.length;
  if (job.status === 'done') {
    const p = await poses(id, n);
    if (p) view.setPoses(p);
  }
  const drawn = performance.now();
  window.slopedemFirstDraw = { blocks: n, ms: drawn, sinceGeometryRequest: drawn - t0,
    geometryFetchAndParseMs: fetched - t0, buildAndFirstRenderMs: built - fetched, posesMs: drawn - built };
  hud.textContent = `${n} blocks · first draw ${(drawn / 1000).toFixed(2)} s after page start`;
  $('#colour-mode').onchange = (e) => view.setMode(e.target.value);
  view.renderer.domElement.addEventListener('click', (e) => showBlock(id, view, view.pick(e.clientX, e.clientY)));
  // Picks block i as a click on it would (the browser tests use it to pick without aiming).
  window.slopedemPick = (i) => showBlock(id, view, i);
  frames(id, view);
  return view;
}

function showBlock(id, view, b) {
  const box = $('#pick-info');
  if (b === null) { box.innerHTML = '<span class="muted">No block there.</span>'; return; }
  const blk = view.doc.blocks[b], p = view.poses, o = b * 10;
  const vec = (k) => (p ? `(${[0, 1, 2].map((i) => fmt(p[o + k + i])).join(', ')})` : '—');
  const mag = (k) => (p ? fmt(Math.hypot(p[o + k], p[o + k + 1], p[o + k + 2])) : '—');
  box.classList.remove('muted');
  box.innerHTML = `<dl class="kv"><dt>id</dt><dd id="picked-id">${esc(blk.id)}</dd><dt>fixed</dt><dd>${blk.fixed ? 'yes' : 'no'}</dd>
    <dt>sliding</dt><dd>${p ? ((p[o + 9] & 1) ? '<b class="outcome-sliding">yes</b>' : 'no') : '—'}</dd>
    <dt>displacement (m)</dt><dd>${vec(0)}<br>|u| = ${mag(0)}</dd><dt>rotation (rad)</dt><dd>${vec(3)}<br>|θ| = ${mag(3)}</dd>
    <dt>velocity (m/s)</dt><dd>${vec(6)}<br>|v| = ${mag(6)}</dd></dl>`;
  history(id, blk.id);
}

// The picked block's displacement and speed over time, from every page of its history.
async function history(id, block) {
  const box = $('#pick-history');
  const q = (from) => `/v1/jobs/${id}/history?block=${encodeURIComponent(block)}&from_step=${from}&limit=100000`;
  const records = [];
  for (let from = 0, pages = 0; pages < 100; pages++) {
    const r = await json(q(from));
    if (!r.ok || !r.body || !Array.isArray(r.body.records)) {
      if (!records.length) { box.innerHTML = '<p class="muted">No history stored for this block (the scene\'s control.history does not list it).</p>'; return; }
      break;
    }
    records.push(...r.body.records);
    if (r.body.next_from_step === null || r.body.records.length === 0) break;
    from = r.body.next_from_step;
  }
  box.innerHTML = '<div id="history-chart"></div><div id="speed-chart"></div><button id="dl-history" type="button">History CSV</button>';
  const u = records.map((h) => [h.time, Math.hypot(...h.displacement)]);
  const v = records.map((h) => [h.time, Math.hypot(...h.velocity)]);
  lineChart($('#history-chart'), [{ name: '|u|', color: '#1f77b4', points: u }], { title: `History of ${block} (${records.length} records)`, xLabel: 'time (s)', yLabel: 'displacement (m)', height: 200, yZero: true });
  lineChart($('#speed-chart'), [{ name: '|v|', color: '#d62728', points: v }], { title: `Speed of ${block}`, xLabel: 'time (s)', yLabel: 'velocity (m/s)', height: 160, yZero: true });
  $('#dl-history').onclick = async () => {
    const x = await api(`/v1/jobs/${id}/history?block=${encodeURIComponent(block)}&format=csv`);
    download(`${id}-${block}-history.csv`, await x.blob());
  };
}

// The step slider, when the frames route answers (it needs control.history "all"). A
// factor-of-safety job steps through the trial its 3D view shows.
async function frames(id, view) {
  const summary = await json(`/v1/jobs/${id}/summary`);
  const fos = summary.ok && summary.body ? summary.body.fos : null;
  const trial = fos ? fos.shown_trial : 0;
  const probe = await api(`/v1/jobs/${id}/frames?step=0&trial=${trial}`);
  if (probe.status !== 200) return;
  const job = (await json(`/v1/jobs/${id}`)).body;
  const slider = $('#step-slider');
  slider.max = String(summary.ok && summary.body ? summary.body.steps : job.progress.step);
  slider.value = slider.max;
  $('#frames-box').hidden = false;
  $('#step-label').textContent = slider.value;
  // Each step is one f32 frame (40 bytes a block: 4 MB for 10^5 blocks), coloured by the
  // slide flags at that step.
  slider.onchange = async () => {
    $('#step-label').textContent = slider.value;
    const r = await api(`/v1/jobs/${id}/frames?step=${slider.value}&trial=${trial}&format=f32`);
    if (!r.ok) return;
    const p = new Float32Array(await r.arrayBuffer());
    if (p.length !== view.doc.blocks.length * 10) return;
    const step = Number(r.headers.get('X-Step'));
    $('#step-label').textContent = `step ${step} · t = ${fmt(Number(r.headers.get('X-Time')))} s`;
    view.setPoses(p);
    window.slopedemFrameStep = step;
  };
}

// ---- routing ------------------------------------------------------------------------------
function start() {
  $('#token-button').onclick = () => askToken().then((saved) => saved && route());
  route();
}

function route() {
  const m = location.pathname.match(/^\/jobs\/([^/]+)$/);
  if (m) renderJob(decodeURIComponent(m[1]));
  else renderHome();
}

start();
