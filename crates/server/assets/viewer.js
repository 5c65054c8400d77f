// The swarmsteer live viewer: draws the field and the swarm the server streams, and
// sends the person's changes to the JSON API (the same API scripts use).
'use strict';

(() => {
  // What tests and scripts can read: frames received and drawn, errors seen.
  const viewer = (window.viewer = {
    frames: 0,
    drawn: 0,
    fps: 0,
    errors: [],
    step: -1,
    robotsDrawn: 0,
    fieldVersion: 0,
    state: null,
  });
  window.addEventListener('error', (e) => viewer.errors.push(String(e.message)));
  window.addEventListener('unhandledrejection', (e) => viewer.errors.push(String(e.reason)));

  const $ = (id) => document.getElementById(id);
  const canvas = $('map');
  const ctx = canvas.getContext('2d');
  const compass = $('compass');
  const reachCanvas = $('reach');

  let field = null; // the field picture: meta, classes, colour indices, isocurves
  let background = null; // the field drawn at the canvas's resolution
  let frame = null; // the latest frame
  let state = null; // the latest /api/state (without positions)
  let dirty = true;
  let loadingField = false;
  let refreshing = false;
  let tool = 'target';
  let drag = null;
  const reach = { reached: [], agents: 0, marks: [] };
  const show = { phi: true, iso: true, arrows: true };
  // Map to canvas: device pixel = offset + (map coordinate + 0.5) · scale.
  const view = { scale: 1, ox: 0, oy: 0, dpr: 1 };

  // ---------------------------------------------------------------- the API
  function message(text, bad) {
    const m = $('message');
    m.textContent = text;
    m.classList.toggle('bad', Boolean(bad));
  }

  async function post(path, body) {
    let r;
    try {
      r = await fetch(path, {
        method: 'POST',
        headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify(body),
      });
    } catch (e) {
      message(`${path}: ${e}`, true);
      return null;
    }
    let v = null;
    try {
      v = await r.json();
    } catch (e) {
      v = { error: `${r.status} ${r.statusText}` };
    }
    if (!r.ok) {
      message(v && v.error ? v.error : `${r.status} ${r.statusText}`, true);
      return null;
    }
    return v;
  }

  // A request that failed (the server stopped, say): shown, not thrown.
  function report(e) {
    message(String(e), true);
  }

  async function getJson(path) {
    const r = await fetch(path);
    if (!r.ok) throw new Error(`${path}: ${r.status}`);
    return r.json();
  }

  // ---------------------------------------------------------------- the field
  async function loadField() {
    if (loadingField) return;
    loadingField = true;
    try {
      for (let attempt = 0; attempt < 5; attempt++) {
        const meta = await getJson('/api/field');
        const r = await fetch('/api/field.bin');
        if (!r.ok) throw new Error(`/api/field.bin: ${r.status}`);
        const buf = await r.arrayBuffer();
        const dv = new DataView(buf);
        if (dv.getUint32(0, true) !== 0x31505753) throw new Error('not a field picture');
        const version = dv.getUint32(4, true);
        if (version !== meta.version) continue; // changed in between: again
        const w = dv.getUint32(8, true);
        const h = dv.getUint32(12, true);
        const m = dv.getUint32(16, true);
        const classes = new Uint8Array(buf, 20, w * h);
        const index = new Uint8Array(buf, 20 + w * h, w * h);
        const segments = new Float32Array(buf.slice(20 + 2 * w * h, 20 + 2 * w * h + 16 * m));
        field = { meta, version, w, h, classes, index, segments, colour: colourLayers(meta, w, h, classes, index) };
        viewer.fieldVersion = version;
        background = null;
        dirty = true;
        break;
      }
    } finally {
      loadingField = false;
    }
    if (frame && field && frame.fieldVersion !== field.version) loadField().catch(report);
  }

  // The map at one pixel per map pixel: with φ as colour, and without.
  function colourLayers(meta, w, h, classes, index) {
    const make = (withPhi) => {
      const c = document.createElement('canvas');
      c.width = w;
      c.height = h;
      const g = c.getContext('2d');
      const img = g.createImageData(w, h);
      const px = img.data;
      const lut = meta.colormap;
      const col = meta.colours;
      for (let i = 0; i < w * h; i++) {
        let rgb;
        switch (classes[i]) {
          case 0: rgb = col.obstacle; break;
          case 2: rgb = col.unreachable; break;
          default: rgb = withPhi ? lut[index[i]] : [92, 96, 106];
        }
        px[4 * i] = rgb[0];
        px[4 * i + 1] = rgb[1];
        px[4 * i + 2] = rgb[2];
        px[4 * i + 3] = 255;
      }
      g.putImageData(img, 0, 0);
      return c;
    };
    return { phi: make(true), plain: make(false) };
  }

  // ---------------------------------------------------------------- geometry
  function layout() {
    const dpr = window.devicePixelRatio || 1;
    const rect = canvas.getBoundingClientRect();
    const cw = Math.max(1, Math.round(rect.width * dpr));
    const ch = Math.max(1, Math.round(rect.height * dpr));
    if (canvas.width !== cw || canvas.height !== ch || view.dpr !== dpr) {
      canvas.width = cw;
      canvas.height = ch;
      view.dpr = dpr;
      background = null;
      dirty = true;
    }
    const w = field ? field.w : frame ? frame.w : 1;
    const h = field ? field.h : frame ? frame.h : 1;
    const pad = 8 * dpr;
    const s = Math.max(0.05, Math.min((cw - 2 * pad) / w, (ch - 2 * pad) / h));
    view.scale = s;
    view.ox = Math.round((cw - s * w) / 2);
    view.oy = Math.round((ch - s * h) / 2);
  }

  const toCanvas = (x, y) => [view.ox + (x + 0.5) * view.scale, view.oy + (y + 0.5) * view.scale];

  function toMap(clientX, clientY) {
    const rect = canvas.getBoundingClientRect();
    const dx = (clientX - rect.left) * view.dpr;
    const dy = (clientY - rect.top) * view.dpr;
    return [(dx - view.ox) / view.scale - 0.5, (dy - view.oy) / view.scale - 0.5];
  }

  // For tests and scripts: the client coordinates of map point (x, y).
  viewer.mapToClient = (x, y) => {
    const rect = canvas.getBoundingClientRect();
    const [cx, cy] = toCanvas(x, y);
    return [rect.left + cx / view.dpr, rect.top + cy / view.dpr];
  };

  // ---------------------------------------------------------------- drawing
  function drawBackground() {
    const c = document.createElement('canvas');
    c.width = canvas.width;
    c.height = canvas.height;
    const g = c.getContext('2d');
    g.fillStyle = '#1d1f24';
    g.fillRect(0, 0, c.width, c.height);
    if (!field) return c;
    const s = view.scale;
    g.imageSmoothingEnabled = s < 1;
    g.drawImage(show.phi ? field.colour.phi : field.colour.plain, view.ox, view.oy, field.w * s, field.h * s);
    if (show.iso && field.segments.length) {
      g.strokeStyle = 'rgba(255,255,255,0.6)';
      g.lineWidth = Math.max(1, 0.9 * view.dpr);
      g.beginPath();
      const seg = field.segments;
      for (let k = 0; k + 3 < seg.length; k += 4) {
        const [x0, y0] = toCanvas(seg[k], seg[k + 1]);
        const [x1, y1] = toCanvas(seg[k + 2], seg[k + 3]);
        g.moveTo(x0, y0);
        g.lineTo(x1, y1);
      }
      g.stroke();
    }
    if (show.arrows) {
      const len = 0.8 * field.meta.arrow_spacing * s;
      const head = Math.min(0.45 * len, Math.max(3 * view.dpr, 0.35 * len));
      g.lineWidth = Math.max(1, 1.2 * view.dpr);
      g.lineCap = 'round';
      for (const pass of [0, 1]) {
        g.strokeStyle = pass === 0 ? 'rgba(255,255,255,0.45)' : 'rgba(0,0,0,0.85)';
        g.lineWidth = (pass === 0 ? 3 : 1.2) * view.dpr;
        g.beginPath();
        for (const [x, y, ux, uy] of field.meta.arrows) {
          const [cx, cy] = toCanvas(x, y);
          const tx = cx + (ux * len) / 2;
          const ty = cy + (uy * len) / 2;
          g.moveTo(cx - (ux * len) / 2, cy - (uy * len) / 2);
          g.lineTo(tx, ty);
          g.moveTo(tx - head * (ux - 0.5 * uy), ty - head * (uy + 0.5 * ux));
          g.lineTo(tx, ty);
          g.lineTo(tx - head * (ux + 0.5 * uy), ty - head * (uy - 0.5 * ux));
        }
        g.stroke();
      }
    }
    return c;
  }

  function rgb(a) {
    return `rgb(${a[0]},${a[1]},${a[2]})`;
  }

  function draw() {
    requestAnimationFrame(draw);
    layout();
    if (!dirty) return;
    dirty = false;
    if (!background) background = drawBackground();
    ctx.drawImage(background, 0, 0);
    const dpr = view.dpr;
    const target = (state && state.target) || (field && field.meta.target);
    const radius = state ? state.target_radius : field ? field.meta.target_radius : 0;
    if (frame && frame.n) {
      const col = field ? field.meta.colours : null;
      const colours = col
        ? [rgb(col.active), rgb(col.arrived), rgb(col.cut_off), rgb(col.stuck)]
        : ['#fff', '#28eb5a', '#969696', '#f02828'];
      const size = Math.max(2 * dpr, Math.min(6 * dpr, 1.6 * view.scale));
      const half = size / 2;
      let drawn = 0;
      for (let code = 0; code < 4; code++) {
        ctx.beginPath();
        for (let i = 0; i < frame.n; i++) {
          if (frame.states[i] !== code) continue;
          const [x, y] = toCanvas(frame.xs[i], frame.ys[i]);
          ctx.rect(x - half, y - half, size, size);
          drawn++;
        }
        ctx.fillStyle = colours[code];
        ctx.fill();
        if (size >= 4 * dpr) {
          ctx.lineWidth = dpr * 0.8;
          ctx.strokeStyle = 'rgba(20,20,20,0.9)';
          ctx.stroke();
        }
      }
      viewer.robotsDrawn = drawn;
    }
    if (target) {
      const [tx, ty] = toCanvas(target[0], target[1]);
      const r = Math.max(5 * dpr, radius * view.scale);
      ctx.lineWidth = 2.5 * dpr;
      ctx.strokeStyle = '#e61923';
      ctx.beginPath();
      ctx.arc(tx, ty, r, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.fillStyle = '#e61923';
      ctx.beginPath();
      ctx.arc(tx, ty, 2.5 * dpr, 0, 2 * Math.PI);
      ctx.fill();
    }
    if (drag) drawDrag();
    viewer.drawn++;
  }

  function drawDrag() {
    const s = view.scale;
    if (drag.kind === 'spawn') {
      const [x0, y0] = toCanvas(Math.min(drag.a[0], drag.b[0]) - 0.5, Math.min(drag.a[1], drag.b[1]) - 0.5);
      const [x1, y1] = toCanvas(Math.max(drag.a[0], drag.b[0]) - 0.5, Math.max(drag.a[1], drag.b[1]) - 0.5);
      ctx.setLineDash([6 * view.dpr, 4 * view.dpr]);
      ctx.strokeStyle = '#fde725';
      ctx.lineWidth = 1.5 * view.dpr;
      ctx.strokeRect(x0, y0, x1 - x0, y1 - y0);
      ctx.setLineDash([]);
      return;
    }
    ctx.fillStyle = drag.kind === 'wall' ? 'rgba(43,43,43,0.85)' : 'rgba(255,255,255,0.35)';
    for (const [x0, y0, x1, y1] of drag.rects) {
      const [cx, cy] = toCanvas(x0 - 0.5, y0 - 0.5);
      ctx.fillRect(cx, cy, (x1 - x0) * s, (y1 - y0) * s);
    }
  }

  function drawCompass() {
    const dpr = window.devicePixelRatio || 1;
    const rect = compass.getBoundingClientRect();
    const w = Math.max(1, Math.round(rect.width * dpr));
    const h = Math.max(1, Math.round(rect.height * dpr));
    if (compass.width !== w || compass.height !== h) {
      compass.width = w;
      compass.height = h;
    }
    const g = compass.getContext('2d');
    g.clearRect(0, 0, w, h);
    const cx = w / 2;
    const cy = h / 2;
    const r = Math.min(w, h) / 2 - 4 * dpr;
    g.strokeStyle = '#555a66';
    g.lineWidth = dpr;
    g.beginPath();
    g.arc(cx, cy, r, 0, 2 * Math.PI);
    g.stroke();
    const ux = frame ? frame.ux : 0;
    const uy = frame ? frame.uy : 0;
    if (ux !== 0 || uy !== 0) {
      const tx = cx + ux * r * 0.9;
      const ty = cy + uy * r * 0.9;
      const head = 10 * dpr;
      g.strokeStyle = '#fde725';
      g.lineWidth = 3 * dpr;
      g.lineCap = 'round';
      g.beginPath();
      g.moveTo(cx, cy);
      g.lineTo(tx, ty);
      g.moveTo(tx - head * (ux - 0.5 * uy), ty - head * (uy + 0.5 * ux));
      g.lineTo(tx, ty);
      g.lineTo(tx - head * (ux + 0.5 * uy), ty - head * (uy - 0.5 * ux));
      g.stroke();
    } else {
      g.fillStyle = '#9a9ca5';
      g.beginPath();
      g.arc(cx, cy, 3 * dpr, 0, 2 * Math.PI);
      g.fill();
    }
    const f = (v) => (Number.isFinite(v) ? v.toFixed(2).padStart(6) : '     –');
    const angle = ux !== 0 || uy !== 0 ? ((Math.atan2(uy, ux) * 180) / Math.PI).toFixed(1) + '°' : 'no field';
    const b = frame ? [frame.bx, frame.by, frame.bz] : [NaN, NaN, NaN];
    $('coil').textContent = `u  ${f(ux)} ${f(uy)}\nangle ${angle}\nB mT\n x ${f(b[0])}\n y ${f(b[1])}\n z ${f(b[2])}`;
  }

  function drawReach() {
    const dpr = window.devicePixelRatio || 1;
    const rect = reachCanvas.getBoundingClientRect();
    const w = Math.max(1, Math.round(rect.width * dpr));
    const h = Math.max(1, Math.round(rect.height * dpr));
    if (reachCanvas.width !== w || reachCanvas.height !== h) {
      reachCanvas.width = w;
      reachCanvas.height = h;
    }
    const g = reachCanvas.getContext('2d');
    g.fillStyle = '#1d1f24';
    g.fillRect(0, 0, w, h);
    const pad = 6 * dpr;
    const n = reach.reached.length;
    const agents = Math.max(1, reach.agents);
    const steps = Math.max(10, n);
    const X = (i) => pad + ((w - 2 * pad) * i) / steps;
    const Y = (v) => h - pad - ((h - 2 * pad) * v) / agents;
    g.strokeStyle = '#3a3e48';
    g.lineWidth = dpr;
    g.beginPath();
    for (const v of [0, 0.5, 1]) {
      g.moveTo(pad, Y(v * agents));
      g.lineTo(w - pad, Y(v * agents));
    }
    g.stroke();
    g.strokeStyle = '#6b6f7a';
    g.setLineDash([3 * dpr, 3 * dpr]);
    g.beginPath();
    for (const m of reach.marks) {
      g.moveTo(X(m), pad);
      g.lineTo(X(m), h - pad);
    }
    g.stroke();
    g.setLineDash([]);
    if (n) {
      g.strokeStyle = '#21d07a';
      g.lineWidth = 1.5 * dpr;
      g.beginPath();
      const stride = Math.max(1, Math.floor(n / (w / dpr)));
      for (let i = 0; i < n; i += stride) {
        const x = X(i + 1);
        const y = Y(reach.reached[i]);
        if (i === 0) g.moveTo(x, y);
        else g.lineTo(x, y);
      }
      g.lineTo(X(n), Y(reach.reached[n - 1]));
      g.stroke();
    }
    g.fillStyle = '#9a9ca5';
    g.font = `${11 * dpr}px system-ui, sans-serif`;
    const pct = n ? ((100 * reach.reached[n - 1]) / agents).toFixed(1) : '0.0';
    g.fillText(`${pct} % of ${reach.agents} after ${n} steps`, pad + 2 * dpr, pad + 10 * dpr);
  }

  // ---------------------------------------------------------------- frames
  function decode(buf) {
    const dv = new DataView(buf);
    if (buf.byteLength < 56 || dv.getUint32(0, true) !== 0x31465753) return null;
    const n = dv.getUint32(8, true);
    if (buf.byteLength !== 56 + 5 * n) return null;
    const w = dv.getUint32(32, true);
    const h = dv.getUint32(36, true);
    const xs = new Float32Array(n);
    const ys = new Float32Array(n);
    const sx = w / 65535;
    const sy = h / 65535;
    for (let i = 0; i < n; i++) {
      xs[i] = dv.getUint16(56 + 4 * i, true) * sx - 0.5;
      ys[i] = dv.getUint16(58 + 4 * i, true) * sy - 0.5;
    }
    const flags = dv.getUint8(40);
    return {
      step: dv.getUint32(4, true),
      n,
      reached: dv.getUint32(12, true),
      ux: dv.getFloat32(16, true),
      uy: dv.getFloat32(20, true),
      fieldVersion: dv.getUint32(24, true),
      stateVersion: dv.getUint32(28, true),
      w,
      h,
      running: (flags & 1) !== 0,
      readOnly: (flags & 2) !== 0,
      bx: dv.getFloat32(44, true),
      by: dv.getFloat32(48, true),
      bz: dv.getFloat32(52, true),
      xs,
      ys,
      states: new Uint8Array(buf, 56 + 4 * n, n),
    };
  }

  let received = 0;
  let lastStep = -1;
  let lastStatus = 0;

  function onFrame(buf) {
    const f = decode(buf);
    if (!f) return;
    const previous = frame;
    frame = f;
    viewer.frames++;
    received++;
    viewer.step = f.step;
    if (!field || field.version !== f.fieldVersion) loadField().catch(report);
    if (!state || state.state_version !== f.stateVersion) refreshState().catch(report);
    if (f.step < lastStep || !previous) {
      loadReach().catch(report);
    } else {
      while (reach.reached.length < f.step) reach.reached.push(f.reached);
    }
    lastStep = f.step;
    const now = performance.now();
    if (now - lastStatus > 200) {
      lastStatus = now;
      updateStatus();
    }
    $('play').textContent = f.running ? 'Pause' : 'Play';
    $('play').classList.toggle('running', f.running);
    dirty = true;
  }

  function connect() {
    const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
    const ws = new WebSocket(`${scheme}://${location.host}/api/ws`);
    ws.binaryType = 'arraybuffer';
    ws.onmessage = (ev) => {
      if (ev.data instanceof ArrayBuffer) onFrame(ev.data);
    };
    ws.onclose = () => {
      $('status').textContent = 'disconnected: reconnecting…';
      setTimeout(connect, 1000);
    };
  }

  setInterval(() => {
    viewer.fps = received;
    received = 0;
    updateStatus();
  }, 1000);

  function updateStatus() {
    if (!frame) return;
    const agents = state ? state.agents : frame.n;
    $('status').textContent = `step ${frame.step} · reached ${frame.reached}/${agents} · ${frame.n} robots · ${viewer.fps} frames/s`;
  }

  // ---------------------------------------------------------------- state
  async function refreshState() {
    if (refreshing) return;
    refreshing = true;
    try {
      const s = await getJson('/api/state?positions=false');
      state = viewer.state = s;
      applyState(s);
    } finally {
      refreshing = false;
    }
    if (frame && state && state.state_version !== frame.stateVersion) refreshState().catch(report);
  }

  async function loadReach() {
    const r = await getJson('/api/reach');
    const every = r.every || 1;
    reach.reached = [];
    for (let i = 0; i < r.steps; i++) {
      reach.reached.push(r.reached[Math.min(r.reached.length - 1, Math.floor(i / every))] || 0);
    }
    reach.agents = r.agents;
    reach.marks = r.marks;
  }

  function applyState(s) {
    $('name').textContent = `${s.name} · ${s.map[0]}×${s.map[1]} · solve ${s.solve_ms.toFixed(1)} ms`;
    document.body.classList.toggle('read-only', s.read_only);
    $('readonly').hidden = !s.read_only;
    const policy = $('policy');
    const names = s.policies.includes(s.policy) ? s.policies : [s.policy, ...s.policies];
    if (policy.options.length !== names.length || [...policy.options].some((o, i) => o.value !== names[i])) {
      policy.innerHTML = '';
      for (const n of names) policy.add(new Option(n, n));
    }
    policy.value = s.policy;
    if (document.activeElement !== $('noise')) $('noise').value = s.noise;
    $('motion').value = s.motion;
    if (document.activeElement !== $('count')) $('count').value = s.robots;
    if (document.activeElement !== $('speed')) {
      $('speed').value = Math.round(25 * Math.log10(Math.max(1, s.steps_per_s)));
      $('speed-out').textContent = Math.round(s.steps_per_s);
    }
    reach.agents = s.agents;
    if (s.read_only) reach.marks = reach.marks || [];
    dirty = true;
  }

  // ---------------------------------------------------------------- controls
  const control = (action) => post('/api/control', { action });

  $('play').addEventListener('click', () => control(frame && frame.running ? 'pause' : 'play'));
  $('step').addEventListener('click', () => control('step'));
  $('reset').addEventListener('click', async () => {
    if (await control('reset')) message('reset to the start');
  });
  const stepsPerS = () => Math.max(1, Math.round(Math.pow(10, $('speed').value / 25)));
  $('speed').addEventListener('input', () => ($('speed-out').textContent = stepsPerS()));
  $('speed').addEventListener('change', () => post('/api/settings', { steps_per_s: stepsPerS() }));
  $('policy').addEventListener('change', async () => {
    if (await post('/api/policy', { name: $('policy').value })) message(`policy ${$('policy').value}`);
  });
  $('noise').addEventListener('change', () => {
    const v = Number($('noise').value);
    post('/api/settings', { noise: Number.isFinite(v) ? v : 0 });
  });
  $('motion').addEventListener('change', () => {
    const motion = $('motion').value;
    // The grid world moves one cell per step, without Brownian noise.
    post('/api/settings', motion === 'grid' ? { motion, noise: 0, speed: 1 } : { motion });
  });
  $('respawn').addEventListener('click', () => post('/api/spawn', { count: Math.round(Number($('count').value)) }));
  $('brush').addEventListener('input', () => ($('brush-out').textContent = $('brush').value));
  for (const r of document.querySelectorAll('input[name=tool]')) {
    r.addEventListener('change', () => {
      tool = r.value;
      hint();
    });
  }
  for (const [id, key] of [['show-phi', 'phi'], ['show-iso', 'iso'], ['show-arrows', 'arrows']]) {
    $(id).addEventListener('change', () => {
      show[key] = $(id).checked;
      background = null;
      dirty = true;
    });
  }

  function hint() {
    const text = {
      target: 'click: move the target there',
      wall: 'drag: draw walls',
      erase: 'drag: erase walls',
      spawn: 'drag a rectangle: the robots start there',
    }[tool];
    $('hint').textContent = state && state.read_only ? 'read-only' : text;
  }

  // ---------------------------------------------------------------- the mouse
  function brushRect(p) {
    const b = Number($('brush').value);
    const x = Math.round(p[0]);
    const y = Math.round(p[1]);
    const lo = Math.floor((b - 1) / 2);
    return [x - lo, y - lo, x - lo + b, y - lo + b];
  }

  function addStroke(drag, p) {
    const last = drag.last;
    const b = Number($('brush').value);
    const d = Math.hypot(p[0] - last[0], p[1] - last[1]);
    const n = Math.max(1, Math.ceil(d / Math.max(1, b / 2)));
    for (let k = 1; k <= n; k++) {
      const q = [last[0] + ((p[0] - last[0]) * k) / n, last[1] + ((p[1] - last[1]) * k) / n];
      const r = brushRect(q);
      const key = r.join(',');
      if (!drag.seen.has(key)) {
        drag.seen.add(key);
        drag.rects.push(r);
      }
    }
    drag.last = p;
  }

  canvas.addEventListener('pointerdown', (ev) => {
    if (!field || (state && state.read_only) || ev.button !== 0) return;
    const p = toMap(ev.clientX, ev.clientY);
    canvas.setPointerCapture(ev.pointerId);
    if (tool === 'target') {
      drag = { kind: 'target' };
    } else if (tool === 'spawn') {
      drag = { kind: 'spawn', a: p, b: p };
    } else {
      drag = { kind: tool, rects: [], seen: new Set(), last: p };
      addStroke(drag, p);
    }
    dirty = true;
  });

  canvas.addEventListener('pointermove', (ev) => {
    if (!drag) return;
    const p = toMap(ev.clientX, ev.clientY);
    if (drag.kind === 'spawn') drag.b = p;
    else if (drag.kind !== 'target') addStroke(drag, p);
    dirty = true;
  });

  canvas.addEventListener('pointerup', async (ev) => {
    if (!drag) return;
    const d = drag;
    const p = toMap(ev.clientX, ev.clientY);
    drag = null;
    dirty = true;
    if (d.kind === 'target') {
      const t = [Math.round(p[0]), Math.round(p[1])];
      const v = await post('/api/target', { target: t });
      if (v) message(`target (${t[0]}, ${t[1]}): re-solved in ${v.solve_ms.toFixed(1)} ms (${v.iterations} iterations)`);
    } else if (d.kind === 'spawn') {
      d.b = p;
      const x0 = Math.max(0, Math.min(d.a[0], d.b[0]) + 0.5);
      const y0 = Math.max(0, Math.min(d.a[1], d.b[1]) + 0.5);
      const x1 = Math.max(d.a[0], d.b[0]) + 0.5;
      const y1 = Math.max(d.a[1], d.b[1]) + 0.5;
      if (x1 - x0 < 1 || y1 - y0 < 1) return;
      const count = Math.round(Number($('count').value));
      const v = await post('/api/spawn', { count, regions: [[x0, y0, x1, y1]] });
      if (v) message(`${v.robots} robots placed`);
    } else {
      addStroke(d, p);
      const body = d.kind === 'wall' ? { add: d.rects } : { remove: d.rects };
      const v = await post('/api/walls', body);
      if (v) {
        message(`${v.changed} pixels changed: map prepared in ${v.prepare_ms.toFixed(1)} ms, field solved in ${v.solve_ms.toFixed(1)} ms`);
      }
    }
  });

  canvas.addEventListener('pointercancel', () => {
    drag = null;
    dirty = true;
  });

  window.addEventListener('resize', () => {
    dirty = true;
  });

  // ---------------------------------------------------------------- start
  setInterval(() => {
    drawCompass();
    drawReach();
  }, 100);
  hint();
  refreshState().then(hint, report);
  connect();
  requestAnimationFrame(draw);
})();
