// swimcap operator console. No build step: plain ES2020, served as is by swimcap-server.
// State arrives over the WebSocket (/ws, full state at 2 Hz); actions are REST POSTs
// (docs/console-api.md). Text from the server is only ever set with textContent.
'use strict';

const $ = (id) => document.getElementById(id);
let socket = null;
let reconnectDelay = 500;
let lastState = null;
let lastStateAt = 0;          // performance.now() when lastState arrived
let nameEdited = false;       // the operator typed a take name: stop auto-filling it
let busy = false;             // an action is in flight
const thumbs = new Map();     // camera id -> {tile, img, seq}

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

async function api(path, body) {
  const opts = body === undefined ? { credentials: 'same-origin' } : {
    method: 'POST', credentials: 'same-origin',
    headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
  };
  const res = await fetch(path, opts);
  let json = null;
  try { json = await res.json(); } catch (_) { json = null; }
  if (res.status === 401 && path !== '/api/login') { showLogin('Session expired: log in again.'); }
  return { status: res.status, json };
}

// ---- login ---------------------------------------------------------------------------------
function showLogin(message) {
  if (socket) { socket.onclose = null; socket.close(); socket = null; }
  $('console').hidden = true;
  $('login').hidden = false;
  $('login-error').textContent = message || '';
  $('token').focus();
}

function showConsole() {
  $('login').hidden = true;
  $('console').hidden = false;
  connect();
}

$('login-form').addEventListener('submit', async (ev) => {
  ev.preventDefault();
  const r = await api('/api/login', { token: $('token').value });
  if (r.status === 200) { $('token').value = ''; showConsole(); return; }
  $('login-error').textContent = (r.json && r.json.error && r.json.error.message) || ('login failed (' + r.status + ')');
});

$('logout').addEventListener('click', async () => { await api('/api/logout', {}); showLogin('Logged out.'); });

// ---- live state ----------------------------------------------------------------------------
function connect() {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const ws = new WebSocket(proto + '//' + location.host + '/ws');
  socket = ws;
  ws.onopen = () => { reconnectDelay = 500; setLink(true); };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch (_) { return; }
    if (msg.type === 'state') render(msg);
  };
  ws.onclose = async (ev) => {
    setLink(false);
    if (socket !== ws) return;
    socket = null;
    // A refused handshake or an expired login: ask the REST API which it was.
    const r = await api('/api/state').catch(() => ({ status: 0 }));
    if (r.status === 401) return;  // showLogin() already ran
    setTimeout(() => { if (!socket && !$('console').hidden) connect(); }, reconnectDelay);
    reconnectDelay = Math.min(reconnectDelay * 2, 5000);
    void ev;
  };
  // Keep-alive: some Wi-Fi access points drop idle TCP connections.
  const ping = setInterval(() => {
    if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: 'ping' }));
    else if (ws.readyState > WebSocket.OPEN) clearInterval(ping);
  }, 10000);
}

function setLink(up) {
  const l = $('link');
  l.textContent = up ? 'live' : 'reconnecting';
  l.className = 'badge ' + (up ? 'link-up' : 'link-down');
}

function fmtDuration(ns) {
  if (ns === null || ns === undefined || ns < 0) return '-';
  const tenths = Math.floor(ns / 1e8);
  const m = Math.floor(tenths / 600), s = Math.floor((tenths % 600) / 10), t = tenths % 10;
  return String(m).padStart(2, '0') + ':' + String(s).padStart(2, '0') + '.' + t;
}
function fmtBytes(b) {
  if (b >= 1e12) return (b / 1e12).toFixed(1) + ' TB';
  if (b >= 1e9) return (b / 1e9).toFixed(1) + ' GB';
  return (b / 1e6).toFixed(0) + ' MB';
}
function fmtLeft(s) {
  if (s === null || s === undefined) return 'idle';
  if (s >= 3600) return (s / 3600).toFixed(1) + ' h';
  return Math.floor(s / 60) + ' min';
}

function render(st) {
  lastState = st;
  lastStateAt = performance.now();
  $('session').textContent = st.session || '-';
  const ts = $('take-state');
  ts.textContent = st.take_state;
  ts.className = 'badge ' + (st.take_state === 'recording' ? 'recording' : st.take_state === 'idle' ? 'idle' : '');

  // Alerts banner.
  const alerts = $('alerts');
  alerts.replaceChildren(...st.alerts.map((a) => {
    const d = el('div', 'alert ' + a.level, a.text);
    d.dataset.kind = a.kind;
    return d;
  }));

  // Take control.
  const recording = st.take_state === 'recording';
  if (!nameEdited || recording) {
    if (document.activeElement !== $('take-name')) $('take-name').value = st.next_take_name;
    if (recording) nameEdited = false;
  }
  const blocked = st.start_blockers.length > 0;
  $('blocked').hidden = !blocked || st.take_state !== 'idle';
  $('blockers').replaceChildren(...st.start_blockers.map((b) => el('li', '', b)));
  $('start').disabled = busy || st.take_state !== 'idle' || (blocked && !$('override').checked);
  $('stop').disabled = busy || !recording;
  $('take-current').textContent = st.take ? st.take.id + ' ' + st.take.name : '-';
  $('t0').textContent = st.take && st.take.t0_ns ? 'session ' + (st.take.t0_ns / 1e9).toFixed(3) + ' s' : '-';

  renderNodes(st);
  renderLog(st);
}

function renderNodes(st) {
  const box = $('nodes');
  const seen = new Set();
  const cards = st.nodes.map((n) => {
    const card = el('div', 'node' + (n.connected ? '' : ' gone'));
    card.dataset.node = n.node;
    const head = el('div', 'node-head');
    head.append(el('span', 'name', n.node), el('span', '', n.host));
    head.append(el('span', n.connected ? 'state-ok' : 'state-bad', n.connected ? 'connected · ' + n.state : 'NOT CONNECTED'));
    const unc = (n.clock_uncertainty_ns / 1e3).toFixed(0);
    head.append(el('span', n.clock_synced ? '' : 'state-bad',
      n.clock_synced ? 'clock ' + (n.clock_offset_ns / 1e6).toFixed(3) + ' ms ± ' + unc + ' µs' : 'clock not synced'));
    head.append(el('span', '', 'disk ' + fmtBytes(n.disk_free_bytes) + ' free, ' + fmtLeft(n.disk_seconds_left) +
      (n.disk_seconds_left !== null ? ' left' : '')));
    head.append(el('span', n.drops_rising ? 'rising' : '', 'frames ' + n.frames_written + ' · drops ' + n.frames_dropped));
    head.append(el('span', '', 'v' + (n.software_version || '?')));
    const cams = el('div', 'cams');
    for (const c of n.cameras) {
      seen.add(c.id);
      let t = thumbs.get(c.id);
      if (!t) {
        const tile = el('div', 'cam');
        tile.dataset.camera = c.id;
        const img = el('img');
        img.alt = 'thumbnail of ' + c.id;
        const noimg = el('div', 'noimg', 'no picture');
        const meta = el('div', 'meta');
        tile.append(noimg, meta);
        t = { tile, img, noimg, meta, seq: -1 };
        thumbs.set(c.id, t);
      }
      if (c.thumb_seq > 0 && c.thumb_seq !== t.seq) {
        t.seq = c.thumb_seq;
        t.img.src = '/api/preview?camera=' + encodeURIComponent(c.id) + '&v=' + c.thumb_seq;
        if (t.noimg.parentNode === t.tile) t.tile.replaceChild(t.img, t.noimg);
      }
      const level = c.drop_level || 'none';
      t.tile.className = 'cam' + (c.live ? ' live' : ' lost') + (c.streaming ? ' streaming' : '') +
        (level === 'rising' ? ' drops-rising' : level === 'dropped' ? ' drops-past' : '');
      if (!c.streaming && t.noimg.parentNode === t.tile) t.noimg.textContent = c.live ? 'ready (pictures while armed)' : 'no answer';
      t.meta.replaceChildren(...camMeta(c, level));
      cams.append(t.tile);
    }
    card.append(head, cams);
    return card;
  });
  for (const id of [...thumbs.keys()]) if (!seen.has(id)) thumbs.delete(id);
  box.replaceChildren(...cards);
}

// "1920×1080 uyvy422 25 fps bottom-first": the camera's configured format (from the node's Hello).
function fmtFormat(f) {
  const fps = Number.isInteger(f.fps) ? String(f.fps) : f.fps.toFixed(2);
  const order = f.field_order && f.field_order !== 'progressive' ? ' ' + f.field_order : '';
  return f.width + '×' + f.height + ' ' + f.pixel_format + ' ' + fps + ' fps' + order;
}

// A tile's text: name and state, the camera's configured format, the thumbnail's own size
// (it is scaled down), then the node's own counts for the camera (StatusReport).
function camMeta(c, level) {
  const head = el('div', 'meta-row');
  head.append(el('strong', '', c.camera),
    el('span', c.live ? 'state-ok' : 'state-bad', c.streaming ? 'LIVE' : c.live ? 'READY' : 'LOST'));
  const rows = [head];
  rows.push(c.format ? el('div', 'meta-row format', fmtFormat(c.format)) : el('div', 'meta-row format muted', 'format not reported'));
  if (c.thumb_width) {
    const age = c.thumb_age_ms === null || c.thumb_age_ms === undefined ? '' : ', ' + (c.thumb_age_ms / 1000).toFixed(1) + ' s old';
    rows.push(el('div', 'meta-row thumb muted', 'thumbnail ' + c.thumb_width + '×' + c.thumb_height + age));
  }
  const s = c.stats;
  if (!s) {
    rows.push(el('div', 'meta-row muted', 'no counts from the node'));
    return rows;
  }
  const r1 = el('div', 'meta-row');
  r1.append(el('span', 'fps', s.fps.toFixed(1) + ' fps now'),
    el('span', 'queue' + (s.queue_capacity > 0 && s.queue_depth * 4 >= s.queue_capacity * 3 ? ' rising' : ''),
      'queue ' + s.queue_depth + (s.queue_capacity > 0 ? '/' + s.queue_capacity : '')));
  const r2 = el('div', 'meta-row');
  r2.append(el('span', 'captured', 'captured ' + s.frames_captured), el('span', 'written', 'written ' + s.frames_written));
  const drops = el('div', 'drops drops-' + level,
    s.drops_total === 0 ? 'no drops' : (level === 'rising' ? 'DROPPING: ' : 'drops ') + s.drops_total + ' (' + s.drops_text + ')');
  rows.push(r1, r2, drops);
  if (s.last_error) rows.push(el('div', 'drops drops-rising', s.last_error));
  return rows;
}

const noteDrafts = new Map();  // take id -> text being typed (survives re-renders)
function renderLog(st) {
  const body = $('take-log');
  const focused = document.activeElement && document.activeElement.dataset ? document.activeElement.dataset.take : null;
  if (focused) return;  // do not rebuild under the operator's fingers
  const rows = [...st.take_log].reverse().map((t) => {
    const tr = el('tr', t.current ? 'current' : '');
    tr.dataset.take = t.id;
    tr.append(el('td', '', t.id), el('td', '', t.name),
      el('td', '', t.current ? 'recording' : t.outcome),
      el('td', '', t.current ? fmtDuration(liveElapsed(t)) : fmtDuration(t.duration_ns)));
    const per = el('td');
    for (const [node, c] of Object.entries(t.nodes || {})) {
      per.append(el('div', 'log-node' + (c.drops > 0 ? ' rising' : ''), node + ': ' + c.frames + ' frames, ' + c.drops + ' drops'));
      for (const [cam, k] of Object.entries(t.cameras || {})) {
        if (!cam.startsWith(node + '/')) continue;
        const d = el('div', 'log-cam' + (k.drops > 0 ? ' rising' : ''),
          cam.slice(node.length + 1) + ' ' + k.frames + (k.drops > 0 ? ' / ' + k.drops + ' drops (' + k.drops_text + ')' : ''));
        d.dataset.camera = cam;
        per.append(d);
      }
    }
    tr.append(per);
    const notes = el('td');
    const ul = el('ul');
    for (const n of t.notes) ul.append(el('li', n.kind === 'override' ? 'rising' : '', n.text));
    const form = el('form', 'note-form');
    const input = el('input');
    input.placeholder = 'add a note';
    input.maxLength = 2000;
    input.dataset.take = t.id;
    input.value = noteDrafts.get(t.id) || '';
    input.addEventListener('input', () => noteDrafts.set(t.id, input.value));
    const add = el('button', 'small', 'Add');
    add.type = 'submit';
    form.append(input, add);
    form.addEventListener('submit', async (ev) => {
      ev.preventDefault();
      const r = await api('/api/notes', { take: t.id, text: input.value });
      if (r.status === 200) { noteDrafts.delete(t.id); input.value = ''; input.blur(); }
      else $('action-error').textContent = (r.json && r.json.error && r.json.error.message) || 'note failed';
    });
    notes.append(ul, form);
    tr.append(notes);
    return tr;
  });
  body.replaceChildren(...rows);
}

function liveElapsed(take) {
  if (!lastState || !take || !take.t0_ns) return null;
  const nowNs = lastState.session_ns + (lastState.status_age_ms >= 0 ? lastState.status_age_ms * 1e6 : 0) +
    (performance.now() - lastStateAt) * 1e6;
  return nowNs - take.t0_ns;
}

setInterval(() => {
  if (!lastState) return;
  const t = lastState.take;
  $('timer').textContent = t && lastState.take_state === 'recording' ? fmtDuration(Math.max(0, liveElapsed(t))) :
    t ? fmtDuration(t.duration_ns) : '00:00.0';
}, 100);

// ---- actions -------------------------------------------------------------------------------
$('take-name').addEventListener('input', () => { nameEdited = true; });
$('override').addEventListener('change', () => { if (lastState) render(lastState); });

async function action(path, body) {
  busy = true;
  $('action-error').textContent = '';
  if (lastState) render(lastState);
  try {
    const r = await api(path, body);
    if (r.status !== 200) {
      $('action-error').textContent = (r.json && r.json.error && r.json.error.message) || ('failed (' + r.status + ')');
    }
    return r;
  } finally {
    busy = false;
    if (lastState) render(lastState);
  }
}

$('start').addEventListener('click', async () => {
  const body = { name: $('take-name').value.trim() };
  if ($('override').checked) { body.override = true; body.reason = $('override-reason').value; }
  const r = await action('/api/take/start', body);
  if (r.status === 200) { nameEdited = false; $('override').checked = false; $('override-reason').value = ''; }
});
$('stop').addEventListener('click', () => action('/api/take/stop', {}));

// ---- start ---------------------------------------------------------------------------------
(async () => {
  const r = await api('/api/state').catch(() => ({ status: 0 }));
  if (r.status === 200) { render(r.json); showConsole(); } else if (r.status !== 401) showLogin('Server unreachable.');
})();
