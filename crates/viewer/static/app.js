// The viewer page: frames from /api/stream, everything else through the JSON API.
'use strict';

const $ = (id) => document.getElementById(id);
const image = $('image');
const overlay = $('overlay');
const ctx = image.getContext('2d');
const octx = overlay.getContext('2d');
const form = $('controls');
const scratch = document.createElement('canvas');

// What the browser tests look at.
// moveLatencies: ms from sending a camera move to the first frame of the restart it caused.
const viewer = (window.viewer = { frames: 0, header: null, state: null, bvhSegments: 0, lastPixel: null, moveLatencies: [] });
let awaiting = null; // { generation, t0 } of the last camera move

let state = null;
let bvh = { on: false, depth: 1 };

function showError(msg) {
  $('error').textContent = msg || '';
}

async function api(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) {
    opts.headers['Content-Type'] = 'application/json';
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(path, opts);
  const text = await r.text();
  let data = null;
  try { data = JSON.parse(text); } catch (_) { data = { text }; }
  if (!r.ok) throw new Error((data && data.error) || r.status + ' ' + r.statusText);
  showError('');
  return data;
}

function fillSelect(name, values, labels) {
  const sel = form.elements[name];
  sel.innerHTML = '';
  values.forEach((v, i) => {
    const o = document.createElement('option');
    o.value = String(v);
    o.textContent = labels ? labels[i] : String(v);
    sel.appendChild(o);
  });
}

function applyState(s) {
  state = s;
  viewer.state = s;
  const c = s.choices, st = s.settings;
  $('scene-name').textContent = s.scene.name;
  if (image.width !== s.scene.width || image.height !== s.scene.height) {
    image.width = overlay.width = s.scene.width;
    image.height = overlay.height = s.scene.height;
  }
  fillSelect('integrator', c.integrators);
  fillSelect('direct', c.directs);
  fillSelect('sampler', c.samplers);
  fillSelect('tonemap', c.tonemaps);
  fillSelect('view', c.views);
  fillSelect('envmap', c.envmaps.map((_, i) => i), c.envmaps);
  const bounces = ['all'];
  for (let k = 0; k <= st.max_depth; k++) bounces.push(String(k));
  fillSelect('only_bounce', bounces);
  const f = form.elements;
  for (const k of ['integrator', 'direct', 'spp', 'max_depth', 'light_samples', 'sampler', 'lens_radius',
    'focal_distance', 'aperture', 'envmap', 'exposure', 'tonemap', 'view', 'seed']) {
    f[k].value = String(st[k]);
  }
  f.focal_distance.value = Number(st.focal_distance).toPrecision(5);
  f.only_bounce.value = st.only_bounce === null ? 'all' : String(st.only_bounce);
  f.clamp.value = st.clamp === null ? '' : String(st.clamp);
  f.adaptive_on.checked = st.adaptive !== null;
  if (st.adaptive) {
    f.adaptive_batch.value = st.adaptive[0];
    f.adaptive_tol.value = st.adaptive[1];
  }
  $('clients').textContent = s.clients > 1 ? s.clients + ' tabs share this view' : '';
}

function readSettings() {
  const f = form.elements;
  const num = (k) => Number(f[k].value);
  return {
    integrator: f.integrator.value,
    direct: f.direct.value,
    spp: Math.round(num('spp')),
    max_depth: Math.round(num('max_depth')),
    light_samples: Math.round(num('light_samples')),
    sampler: f.sampler.value,
    lens_radius: num('lens_radius'),
    focal_distance: num('focal_distance'),
    aperture: f.aperture.value.trim(),
    envmap: Math.round(num('envmap')),
    exposure: num('exposure'),
    tonemap: f.tonemap.value,
    view: f.view.value,
    only_bounce: f.only_bounce.value === 'all' ? null : Number(f.only_bounce.value),
    clamp: f.clamp.value.trim() === '' ? null : num('clamp'),
    adaptive: f.adaptive_on.checked ? [Math.max(1, Math.round(num('adaptive_batch'))), num('adaptive_tol')] : null,
    seed: Math.max(0, Math.round(num('seed'))),
  };
}

async function sendSettings(settings) {
  try {
    applyState(await api('POST', '/api/settings', settings));
  } catch (e) {
    showError(e.message);
    if (state) applyState(state);
  }
}

form.addEventListener('change', () => sendSettings(readSettings()));
form.addEventListener('submit', (e) => e.preventDefault());

function changeSetting(fn) {
  if (!state) return;
  const s = Object.assign({}, state.settings);
  fn(s);
  sendSettings(s);
}

// ---- Frames ----------------------------------------------------------------------------

function connect() {
  const ws = new WebSocket((location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/api/stream');
  ws.binaryType = 'arraybuffer';
  ws.onmessage = (ev) => {
    const buf = ev.data;
    const n = new DataView(buf).getUint32(0, true);
    const h = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
    const px = new Uint8ClampedArray(buf, 4 + n, h.width * h.height * 4);
    scratch.width = h.width;
    scratch.height = h.height;
    scratch.getContext('2d').putImageData(new ImageData(px, h.width, h.height), 0, 0);
    ctx.imageSmoothingEnabled = !h.preview;
    ctx.drawImage(scratch, 0, 0, image.width, image.height);
    viewer.frames += 1;
    viewer.header = h;
    if (awaiting && awaiting.generation && h.generation >= awaiting.generation) {
      viewer.moveLatencies.push(performance.now() - awaiting.t0);
      awaiting = null;
    }
    const eta = Number.isFinite(h.eta_s) && !h.done ? ' · ETA ' + h.eta_s.toFixed(1) + ' s' : '';
    const what = h.preview ? 'preview (1/' + Math.round(image.width / h.width) + ' resolution)'
      : h.spp_done + ' / ' + h.spp_target + ' spp';
    $('status').textContent = what + ' · ' + (h.rays_per_s / 1e6).toFixed(2) + ' Mrays/s' + eta +
      ' · ' + h.elapsed_s.toFixed(1) + ' s' + (h.done ? ' · done' : '');
    $('clients').textContent = h.clients > 1 ? h.clients + ' tabs share this view' : '';
  };
  ws.onclose = () => {
    $('status').textContent = 'disconnected: is `pathtracer view` still running? retrying…';
    setTimeout(connect, 1000);
  };
}

// ---- Camera ------------------------------------------------------------------------------

// Moves are coalesced: at most one request in flight, the deltas in between are summed.
const pending = { orbit: [0, 0], pan: [0, 0], zoom: 0 };
let inFlight = false;

async function flushCamera() {
  if (inFlight) return;
  const ops = [];
  if (pending.orbit[0] || pending.orbit[1]) ops.push({ op: 'orbit', dx: pending.orbit[0], dy: pending.orbit[1] });
  if (pending.pan[0] || pending.pan[1]) ops.push({ op: 'pan', dx: pending.pan[0], dy: pending.pan[1] });
  if (pending.zoom) ops.push({ op: 'zoom', steps: pending.zoom });
  pending.orbit = [0, 0]; pending.pan = [0, 0]; pending.zoom = 0;
  if (!ops.length) return;
  inFlight = true;
  try {
    let last = null;
    const t0 = performance.now();
    for (const op of ops) last = await api('POST', '/api/camera', op);
    if (last) {
      awaiting = { generation: last.generation, t0 };
      applyState(last.state);
    }
    if (bvh.on) await drawBvh();
  } catch (e) {
    showError(e.message);
  } finally {
    inFlight = false;
  }
  if (pending.orbit[0] || pending.orbit[1] || pending.pan[0] || pending.pan[1] || pending.zoom) flushCamera();
}

async function cameraOp(op) {
  try {
    const r = await api('POST', '/api/camera', op);
    applyState(r.state);
    if (bvh.on) await drawBvh();
  } catch (e) { showError(e.message); }
}

function toImage(ev) {
  const r = image.getBoundingClientRect();
  return [(ev.clientX - r.left) * image.width / r.width, (ev.clientY - r.top) * image.height / r.height];
}

let drag = null;
image.addEventListener('contextmenu', (e) => e.preventDefault());
image.addEventListener('pointerdown', (e) => {
  const [x, y] = toImage(e);
  drag = { x, y, x0: x, y0: y, pan: e.button === 2 || e.shiftKey, button: e.button, moved: false };
  image.setPointerCapture(e.pointerId);
  $('stage').focus();
});
image.addEventListener('pointermove', (e) => {
  if (!drag) return;
  const [x, y] = toImage(e);
  const dx = x - drag.x, dy = y - drag.y;
  drag.x = x; drag.y = y;
  if (Math.hypot(x - drag.x0, y - drag.y0) > 3) drag.moved = true;
  if (!drag.moved) return;
  const t = drag.pan ? pending.pan : pending.orbit;
  t[0] += dx; t[1] += dy;
  flushCamera();
});
image.addEventListener('pointerup', (e) => {
  if (!drag) return;
  const d = drag;
  drag = null;
  if (d.moved) return;
  const [x, y] = toImage(e);
  if (d.button === 2) focusAt(x, y);
  else if (d.button === 0) {
    inspect(x, y);
    if (state && state.settings.lens_radius > 0) focusAt(x, y);
  }
});
image.addEventListener('wheel', (e) => {
  e.preventDefault();
  pending.zoom += -Math.sign(e.deltaY) * Math.min(3, Math.abs(e.deltaY) / 100 || 1);
  flushCamera();
}, { passive: false });

async function focusAt(x, y) {
  try {
    const r = await api('POST', '/api/focus', { x, y });
    applyState(r.state);
    $('saved').textContent = 'focal distance ' + r.focal_distance.toPrecision(4);
  } catch (e) { showError(e.message); }
}

async function inspect(x, y) {
  const xi = Math.floor(x), yi = Math.floor(y);
  try {
    const p = await api('GET', '/api/pixel?x=' + xi + '&y=' + yi);
    viewer.lastPixel = p;
    const f = (v) => v.map((c) => c.toPrecision(4)).join(', ');
    $('inspector').textContent = '(' + p.x + ', ' + p.y + '): ' + p.samples + ' samples in ' + p.passes +
      ' passes; mean (' + f(p.mean) + ')' + (p.std_error ? '; std. error (' + f(p.std_error) + ')' : '; std. error needs 2 passes');
  } catch (e) {
    $('inspector').textContent = e.message;
  }
}

// ---- BVH -----------------------------------------------------------------------------------

let bvhRequest = 0; // only the latest request draws (an older answer may come later)
async function drawBvh() {
  const token = ++bvhRequest;
  octx.clearRect(0, 0, overlay.width, overlay.height);
  viewer.bvhSegments = 0;
  if (!bvh.on) { $('bvh-info').textContent = ''; return; }
  try {
    const b = await api('GET', '/api/bvh?depth=' + bvh.depth);
    if (token !== bvhRequest || !bvh.on) return;
    bvh.depth = b.depth;
    $('bvh-depth').textContent = b.depth + ' / ' + b.max_depth;
    $('bvh-info').textContent = b.nodes + ' nodes holding ' + b.prims + ' primitives' +
      (b.truncated ? ' (first ' + b.boxes.length + ' drawn)' : '');
    octx.clearRect(0, 0, overlay.width, overlay.height);
    octx.lineWidth = 1;
    let n = 0;
    b.boxes.forEach((box, i) => {
      octx.strokeStyle = 'hsl(' + ((i * 137) % 360) + ', 90%, 60%)';
      octx.beginPath();
      for (const [x0, y0, x1, y1] of box.segments) { octx.moveTo(x0, y0); octx.lineTo(x1, y1); n++; }
      octx.stroke();
    });
    viewer.bvhSegments = n;
  } catch (e) { showError(e.message); }
}

function setBvh(on, depth) {
  bvh.on = on;
  if (depth !== undefined) bvh.depth = Math.max(0, depth);
  $('bvh-on').checked = on;
  drawBvh();
}
$('bvh-on').addEventListener('change', (e) => setBvh(e.target.checked));
$('bvh-up').addEventListener('click', () => setBvh(true, bvh.depth - 1));
$('bvh-down').addEventListener('click', () => setBvh(true, bvh.depth + 1));

// ---- Buttons and keys ------------------------------------------------------------------------

async function saveCamera() {
  try {
    const r = await api('POST', '/api/save-camera');
    $('saved').textContent = 'saved ' + r.path;
  } catch (e) { showError(e.message); }
}
$('save-camera').addEventListener('click', saveCamera);
$('reset-camera').addEventListener('click', () => cameraOp({ op: 'reset' }));

function toggleHelp(show) {
  const h = $('help');
  h.hidden = show === undefined ? !h.hidden : !show;
  $('help-button').setAttribute('aria-expanded', String(!h.hidden));
}
$('help-button').addEventListener('click', () => toggleHelp());

document.addEventListener('keydown', (e) => {
  const t = e.target;
  if (t && (t.tagName === 'INPUT' || t.tagName === 'SELECT' || t.tagName === 'TEXTAREA')) return;
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  const views = state ? state.choices.views : [];
  const key = e.key;
  const actions = {
    ' ': () => cameraOp({ op: 'reset' }),
    r: () => changeSetting(() => {}),
    v: () => setBvh(!bvh.on),
    ArrowUp: () => bvh.on && setBvh(true, bvh.depth - 1),
    ArrowDown: () => bvh.on && setBvh(true, bvh.depth + 1),
    '[': () => changeSetting((s) => { s.spp = Math.max(1, s.spp >> 1); }),
    ']': () => changeSetting((s) => { s.spp = Math.min(65536, s.spp * 2); }),
    '-': () => changeSetting((s) => { s.light_samples = Math.max(1, s.light_samples >> 1); }),
    '_': () => changeSetting((s) => { s.light_samples = Math.max(1, s.light_samples >> 1); }),
    '=': () => changeSetting((s) => { s.light_samples = Math.min(1024, s.light_samples * 2); }),
    '+': () => changeSetting((s) => { s.light_samples = Math.min(1024, s.light_samples * 2); }),
    ',': () => changeSetting((s) => { s.max_depth = Math.max(0, s.max_depth - 1); if (s.only_bounce !== null && s.only_bounce > s.max_depth) s.only_bounce = s.max_depth; }),
    '<': () => changeSetting((s) => { s.max_depth = Math.max(0, s.max_depth - 1); if (s.only_bounce !== null && s.only_bounce > s.max_depth) s.only_bounce = s.max_depth; }),
    '.': () => changeSetting((s) => { s.max_depth = Math.min(64, s.max_depth + 1); }),
    '>': () => changeSetting((s) => { s.max_depth = Math.min(64, s.max_depth + 1); }),
    k: () => changeSetting((s) => { s.lens_radius = Math.max(0, +(s.lens_radius - 0.05).toFixed(4)); }),
    l: () => changeSetting((s) => { s.lens_radius = +(s.lens_radius + 0.05).toFixed(4); }),
    ';': () => changeSetting((s) => { s.focal_distance = Math.max(0.001, s.focal_distance - 0.1); }),
    "'": () => changeSetting((s) => { s.focal_distance = s.focal_distance + 0.1; }),
    d: saveCamera,
    s: () => { location.href = '/api/image.png'; },
    h: () => toggleHelp(),
    '?': () => toggleHelp(),
    Escape: () => toggleHelp(false),
  };
  const n = Number(key);
  let act = actions[key.length === 1 ? key.toLowerCase() : key] || actions[key];
  if (!act && n >= 1 && n <= views.length) act = () => changeSetting((s) => { s.view = views[n - 1]; });
  if (act) {
    e.preventDefault();
    act();
  }
});

(async () => {
  try {
    applyState(await api('GET', '/api/state'));
  } catch (e) { showError(e.message); }
  connect();
})();
