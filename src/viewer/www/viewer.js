// colonray view: the page. Plain JavaScript, no build step, nothing loaded from elsewhere.
// The server renders; this page sends the view (scene overrides + camera) and draws the
// frames of the progressive stream it gets back (docs/viewer.md).
'use strict';

const state = {
  session: null,
  sets: {},            // "section.key" -> TOML value text, the page's overrides
  camera: null,        // {mode:"path", s, yaw, pitch} or {mode:"free", position, forward, up}
  mode: 'single',
  lastPose: null,      // the pose of the last frame (position, look_at, up)
  controller: null,    // AbortController of the current frame stream
  inputTime: 0,
  splitImages: null,
};
// For tests and benchmarks: what the page shows and how long it took.
window.colonray = { state, stats: { firstFrameMs: [], finalMs: [], frames: 0 }, last: null, refined: false, requestId: 0 };

const $ = (id) => document.getElementById(id);
const STEP_MM = 2, TURN_DEG = 5, LOOK_DEG_PER_PX = 0.2;

function showError(message) {
  const e = $('error');
  e.hidden = !message;
  e.textContent = message || '';
}

async function api(path, options) {
  const res = await fetch(path, options);
  const body = await res.json();
  if (!res.ok) throw new Error(body.error || res.statusText);
  return body;
}

// --- vectors ---
const add = (a, b) => a.map((v, i) => v + b[i]);
const scale = (a, s) => a.map((v) => v * s);
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => scale(a, 1 / Math.hypot(a[0], a[1], a[2]));
function rotate(v, axis, deg) {  // Rodrigues
  const k = norm(axis), a = deg * Math.PI / 180, c = Math.cos(a), s = Math.sin(a);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

// --- camera ---
// A free camera from the scene or a bookmark carries its exact look_at until it moves.
function exactToForward(c) {
  if (!c.look_at) return;
  c.forward = add(c.look_at, scale(c.position, -1));
  delete c.look_at;
}
function toFree() {
  if (state.camera.mode === 'free' || !state.lastPose) return;
  const p = state.lastPose;
  state.camera = { mode: 'free', position: p.position, look_at: p.look_at, up: p.up };
}
function move(forwardMm, rightMm, upMm) {
  const c = state.camera;
  if (c.mode === 'path') {
    const len = state.session.path_length_mm || 0;
    c.s = Math.min(len, Math.max(0, c.s + forwardMm));
    c.yaw += rightMm / STEP_MM * TURN_DEG;
  } else {
    exactToForward(c);
    const f = norm(c.forward), r = norm(cross(f, c.up)), u = norm(cross(r, f));
    c.position = add(add(add(c.position, scale(f, forwardMm)), scale(r, rightMm)), scale(u, upMm));
  }
  requestFrame();
}
function look(dxPx, dyPx) {
  const c = state.camera;
  if (c.mode === 'path') {
    c.yaw += dxPx * LOOK_DEG_PER_PX;
    c.pitch = Math.max(-89, Math.min(89, c.pitch - dyPx * LOOK_DEG_PER_PX));
  } else {
    exactToForward(c);
    let f = norm(c.forward);
    f = rotate(f, c.up, -dxPx * LOOK_DEG_PER_PX);
    const r = norm(cross(f, c.up));
    const pitched = rotate(f, r, -dyPx * LOOK_DEG_PER_PX);
    if (Math.abs(dot(norm(pitched), norm(c.up))) < 0.99) f = pitched;
    c.forward = f;
  }
  requestFrame();
}
function showArc() {
  const c = state.camera, len = state.session.path_length_mm;
  $('arc').textContent = c.mode === 'path'
    ? `arc length ${c.s.toFixed(1)} / ${len.toFixed(1)} mm, look ${c.yaw.toFixed(0)}°, ${c.pitch.toFixed(0)}°`
    : `free camera at [${c.position.map((v) => v.toFixed(1)).join(', ')}] mm`;
}

function viewJson() {
  return { sets: state.sets, camera: state.camera, mode: state.mode };
}

// --- frames ---
function requestFrame() {
  if (state.controller) state.controller.abort();  // a new input cancels the old view
  const controller = new AbortController();
  state.controller = controller;
  state.inputTime = performance.now();
  const id = ++window.colonray.requestId;
  window.colonray.refined = false;
  showArc();
  const body = JSON.stringify(viewJson());
  const post = () => fetch('/api/frame', {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body, signal: controller.signal,
  });
  // A POST on a keep-alive connection the server is closing just then fails without an
  // answer (browsers retry only idempotent requests): send it once more.
  post().catch((e) => { if (e.name === 'AbortError') throw e; return post(); }).then(async (res) => {
    if (!res.ok) {
      const body = await res.json().catch(() => ({ error: res.statusText }));
      markInvalid(body.error);
      showError(body.error);
      window.colonray.lastError = body.error;
      return;
    }
    markInvalid(null);
    showError(null);
    await readStream(res.body.getReader(), id);
  }).catch((e) => { if (e.name !== 'AbortError') showError(String(e)); });
}

async function readStream(reader, id) {
  let buf = new Uint8Array(0);
  let first = true;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    const joined = new Uint8Array(buf.length + value.length);
    joined.set(buf); joined.set(value, buf.length);
    buf = joined;
    for (;;) {  // every complete message in the buffer
      if (buf.length < 4) break;
      const n = (buf[0] << 24 | buf[1] << 16 | buf[2] << 8 | buf[3]) >>> 0;
      if (buf.length < 4 + n) break;
      const header = JSON.parse(new TextDecoder().decode(buf.subarray(4, 4 + n)));
      const total = (header.images || []).reduce((s, i) => s + i.bytes, 0);
      if (buf.length < 4 + n + total) break;
      let off = 4 + n;
      const pngs = (header.images || []).map((i) => { const b = buf.slice(off, off + i.bytes); off += i.bytes; return b; });
      buf = buf.slice(off);
      if (id !== window.colonray.requestId) return;  // superseded
      if (header.error) { showError(header.error); return; }
      await showFrame(header, pngs, first);
      first = false;
    }
  }
}

function toBase64(bytes) {
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

function canvasFor(i, label, w, h) {
  const frames = $('frames');
  let fig = frames.children[i];
  if (!fig) {
    fig = document.createElement('figure');
    fig.appendChild(document.createElement('canvas'));
    fig.appendChild(document.createElement('figcaption'));
    frames.appendChild(fig);
  }
  const c = fig.firstChild;
  if (c.width !== w) c.width = w;
  if (c.height !== h) c.height = h;
  fig.lastChild.textContent = label;
  return c;
}

async function showFrame(header, pngs, first) {
  const bitmaps = await Promise.all(pngs.map((p, i) => createImageBitmap(new Blob([p], { type: header.images[i].type }))));
  const labels = header.images.map((i) => i.label);
  const frames = $('frames');
  let count = bitmaps.length;
  if (state.mode === 'split') {
    state.splitImages = bitmaps;
    drawSplit();
    count = 1;
  } else {
    bitmaps.forEach((b, i) => canvasFor(i, labels[i] === 'difference' ? 'difference |mesh − implicit| × 4, magenta: hit mismatch'
      : labels[i] === 'implicit' && state.mode !== 'single' ? 'implicit (reference)' : labels[i], b.width, b.height)
      .getContext('2d').drawImage(b, 0, 0));
  }
  while (frames.children.length > count) frames.lastChild.remove();
  $('split-bar').hidden = state.mode !== 'split';
  showMetrics(header.metrics);
  const sinceInput = performance.now() - state.inputTime;
  const stats = window.colonray.stats;
  stats.frames++;
  if (first) stats.firstFrameMs.push(sinceInput);
  if (header.final) stats.finalMs.push(sinceInput);
  state.lastPose = { position: header.position, look_at: header.look_at, up: header.up };
  const samples = header.target_samples ? `${header.samples}/${header.target_samples} AO samples` : 'no AO';
  $('status').textContent = `${samples} · frame ${header.render_ms.toFixed(0)} ms render + ${header.encode_ms.toFixed(0)} ms encode`
    + ` · ${sinceInput.toFixed(0)} ms since input${header.final ? ' · refined' : ' · refining…'}`;
  if (header.final) {
    window.colonray.last = { header, png: pngs.map(toBase64), labels, view: JSON.parse(JSON.stringify(viewJson())) };
    window.colonray.refined = true;
  }
}

function drawSplit() {
  const [a, b] = state.splitImages || [];
  if (!a || !b) return;
  const c = canvasFor(0, 'mesh (left) / implicit reference (right)', a.width, a.height);
  const x = Math.round(a.width * $('split').value / 100);
  const g = c.getContext('2d');
  g.drawImage(a, 0, 0);
  g.drawImage(b, x, 0, a.width - x, a.height, x, 0, a.width - x, a.height);
  g.fillStyle = '#ff0';
  g.fillRect(x, 0, 1, a.height);
}

function showMetrics(m) {
  const t = $('metrics');
  t.hidden = !m;
  if (!m) return;
  const f = (v, d = 3) => (v === null || v === undefined ? '∞' : Number(v).toFixed(d));
  const rows = [
    ['hit mismatch', `${f(100 * m.hit_mismatch_fraction, 2)} % (mesh only ${m.only_mesh}, implicit only ${m.only_implicit})`],
    ['depth error, mm (RMS / p99 / max)', `${f(m.depth_mm.rms, 4)} / ${f(m.depth_mm.p99, 4)} / ${f(m.depth_mm.max, 4)}`],
    ['depth error, voxels', `${f(m.depth_vox.rms, 4)} / ${f(m.depth_vox.p99, 4)} / ${f(m.depth_vox.max, 4)} (voxel ${f(m.voxel_mm)} mm)`],
    ['normal error, degrees', `${f(m.normal_deg.rms, 2)} / ${f(m.normal_deg.p99, 2)} / ${f(m.normal_deg.max, 2)}`],
    ['image RMSE / PSNR dB / SSIM', `${f(m.image.rmse, 4)} / ${f(m.image.psnr_db, 2)} / ${f(m.image.ssim, 4)}`],
  ];
  t.replaceChildren(...rows.map(([k, v]) => {
    const tr = document.createElement('tr');
    for (const s of [k, v]) { const td = document.createElement('td'); td.textContent = s; tr.appendChild(td); }
    return tr;
  }));
}

// --- controls generated from the scene reference ---
function controlText(c, raw) {  // what an input shows for a TOML value text
  if (raw === null || raw === undefined) return '';
  return c.kind === 'enum' ? raw.replace(/^"|"$/g, '') : raw;
}
function buildControls() {
  const root = $('controls');
  root.replaceChildren();
  const sections = new Map();
  for (const c of state.session.controls) {
    if (!sections.has(c.section)) {
      const fs = document.createElement('fieldset');
      const lg = document.createElement('legend');
      lg.textContent = `[${c.section}]`;
      fs.appendChild(lg);
      root.appendChild(fs);
      sections.set(c.section, fs);
    }
    const full = `${c.section}.${c.key}`;
    const row = document.createElement('div');
    row.className = 'control';
    row.dataset.key = full;
    const label = document.createElement('label');
    label.textContent = c.key;
    label.title = c.meaning;
    label.htmlFor = `ctl-${full}`;
    let input;
    if (c.kind === 'enum' || c.kind === 'bool') {
      input = document.createElement('select');
      const choices = c.kind === 'bool' ? ['true', 'false'] : c.choices;
      for (const v of ['', ...choices]) {
        const o = document.createElement('option');
        o.value = v;
        o.textContent = v === '' ? `(scene: ${controlText(c, c.value) || c.default || 'unset'})` : v;
        input.appendChild(o);
      }
    } else {
      input = document.createElement('input');
      input.type = 'text';
      input.placeholder = c.value ?? c.default ?? '';
      if (c.kind === 'integer' || c.kind === 'number') input.inputMode = 'decimal';
    }
    input.id = `ctl-${full}`;
    input.title = c.meaning;
    input.addEventListener('change', () => {
      const v = input.value.trim();
      if (v === '') delete state.sets[full];
      else state.sets[full] = c.kind === 'enum' ? JSON.stringify(v) : v;
      row.classList.toggle('changed', v !== '');
      requestFrame();
    });
    row.append(label, input);
    sections.get(c.section).appendChild(row);
  }
}
function syncControls() {
  for (const c of state.session.controls) {
    const full = `${c.section}.${c.key}`;
    const input = $(`ctl-${full}`);
    const v = state.sets[full];
    input.value = v === undefined ? '' : controlText(c, v);
    input.parentElement.classList.toggle('changed', v !== undefined);
  }
}
function markInvalid(message) {
  for (const row of document.querySelectorAll('.control')) {
    row.classList.toggle('invalid', !!message && message.includes(row.dataset.key));
  }
}

// --- bookmarks ---
function showBookmarks(list) {
  $('bookmarks').replaceChildren(...list.map((b) => {
    const li = document.createElement('li');
    const load = document.createElement('button');
    load.type = 'button';
    load.textContent = b.name;
    load.title = `load ${b.file}`;
    load.addEventListener('click', () => loadBookmark(b.name));
    const file = document.createElement('a');
    file.href = `/files/bookmarks/${encodeURIComponent(b.name)}.toml`;
    file.textContent = ' scene file';
    li.append(load, file);
    return li;
  }));
}
async function saveBookmark() {
  try {
    const r = await api('/api/bookmarks', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ name: $('bookmark-name').value, view: { ...viewJson(), mode: 'single' } }),
    });
    showBookmarks(r.bookmarks);
    window.colonray.savedBookmark = r.file;
    showError(null);
  } catch (e) { showError(e.message); }
}
async function loadBookmark(name) {
  try {
    const b = await api(`/api/bookmark?name=${encodeURIComponent(name)}`);
    state.sets = b.sets;
    state.camera = b.camera;
    $('camera-mode').value = 'free';
    syncControls();
    requestFrame();
  } catch (e) { showError(e.message); }
}

// --- input ---
function bindInput() {
  document.addEventListener('keydown', (e) => {
    if (e.target.closest && e.target.closest('aside')) return;  // typing in a control
    const s = (e.shiftKey ? 5 : 1) * STEP_MM;
    const keys = {
      w: [s, 0, 0], ArrowUp: [s, 0, 0], s: [-s, 0, 0], ArrowDown: [-s, 0, 0],
      a: [0, -s, 0], ArrowLeft: [0, -s, 0], d: [0, s, 0], ArrowRight: [0, s, 0], q: [0, 0, -s], e: [0, 0, s],
    };
    const m = keys[e.key.length === 1 ? e.key.toLowerCase() : e.key];
    if (!m) return;
    e.preventDefault();
    move(...m);
  });
  let drag = null;
  $('view').addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; $('view').focus(); });
  window.addEventListener('pointerup', () => { drag = null; });
  window.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) < 2) return;
    drag = { x: e.clientX, y: e.clientY };
    look(dx, dy);
  });
  $('mode').addEventListener('change', () => { state.mode = $('mode').value; requestFrame(); });
  $('split').addEventListener('input', drawSplit);
  $('camera-mode').addEventListener('change', () => {
    if ($('camera-mode').value === 'free') toFree();
    else if (state.session.path_length_mm === null) { showError(`no centerline: ${state.session.path_error}`); $('camera-mode').value = 'free'; return; }
    else state.camera = { mode: 'path', s: state.camera.s || 0, yaw: 0, pitch: 0 };
    requestFrame();
  });
  $('bookmark-save').addEventListener('click', saveBookmark);
}

async function start() {
  try {
    state.session = await api('/api/session');
  } catch (e) { showError(`cannot start: ${e.message}`); return; }
  $('scene-name').textContent = state.session.scene;
  state.camera = state.session.camera;
  if (state.camera.mode === 'path') state.camera.s = 0;
  $('camera-mode').value = state.camera.mode;
  buildControls();
  showBookmarks(state.session.bookmarks);
  bindInput();
  window.colonray.ready = true;
  requestFrame();
}
start();
