// glphong tweak: the page. One WebSocket to the server (see glphong/tweak/protocol.py):
// JSON messages out, JSON and binary frames (4-byte header length, JSON header, JPEG) in.
// The page owns the slider state and sends changes; the server renders the newest state.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const el = (tag, cls) => { const e = document.createElement(tag); if (cls) e.className = cls; return e; };
  const LINE = 18;          // px, the editor's line height (style.css --code-line)
  const PAD = 6;            // px, the editor's top padding
  const SOURCE_DEBOUNCE_MS = 120;

  const view = $("view"), frame = $("frame"), ta = $("source"), gutter = $("gutter"), mark = $("mark");

  // What tests and the benchmark read: frames shown, latencies (ms from sending a change to
  // its image decoded), the last frame header, the current error.
  const T = window.glphongTweak = {
    ready: false, stats: { frames: 0, latencies: [], lastSeq: null, lastHeader: null },
    error: null, compiled: 0, send: null,
  };

  let ws = null, seq = 0, init = null, state = null, error = null, currentTab = null;
  let sources = {}, uniformValues = {}, vec3AsColour = {};
  const sentAt = new Map(), sendTimers = {}, scrollPos = {}, liveUrls = [];

  // -- connection -----------------------------------------------------------------------------

  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${proto}//${location.host}/ws`);
    ws.binaryType = "arraybuffer";
    ws.onopen = () => setConnection("connected", "ok");
    ws.onclose = () => setConnection("disconnected: restart glphong tweak, then reload", "bad");
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") onMessage(JSON.parse(ev.data));
      else onFrame(ev.data);
    };
  }

  function setConnection(text, cls) {
    const pill = $("connection");
    pill.textContent = text;
    pill.className = "pill " + cls;
  }

  function send(msg) {
    if (!ws || ws.readyState !== WebSocket.OPEN) return null;
    msg.seq = ++seq;
    sentAt.set(msg.seq, performance.now());
    ws.send(JSON.stringify(msg));
    return msg.seq;
  }
  T.send = send;
  T.sentSeq = () => seq;
  T.state = () => state;

  function onMessage(msg) {
    switch (msg.type) {
      case "init": onInit(msg); break;
      case "compiled":
        T.compiled++;
        clearError();
        buildUniforms(msg.uniforms, msg.unused);
        break;
      case "shader_error": showError(msg); break;
      case "error": notice(msg.message); break;
      default: break;
    }
  }

  function notice(text) {
    const n = $("notice");
    n.textContent = text;
    n.hidden = false;
    clearTimeout(notice.timer);
    notice.timer = setTimeout(() => { n.hidden = true; }, 8000);
  }

  // -- frames ---------------------------------------------------------------------------------

  function onFrame(buf) {
    const n = new DataView(buf).getUint32(0);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
    const blob = new Blob([new Uint8Array(buf, 4 + n)], { type: "image/" + header.format });
    const url = URL.createObjectURL(blob);
    liveUrls.push(url);
    view.src = url;
    view.decode().then(() => {
      if (view.src !== url) return;  // a newer frame took its place
      while (liveUrls.length && liveUrls[0] !== url) URL.revokeObjectURL(liveUrls.shift());
      const now = performance.now();
      let latency = null;
      if (header.seq != null) {
        if (sentAt.has(header.seq)) latency = now - sentAt.get(header.seq);
        for (const k of [...sentAt.keys()]) if (k <= header.seq) sentAt.delete(k);
      }
      const s = T.stats;
      s.frames++;
      s.lastSeq = header.seq;
      s.lastHeader = header;
      if (latency != null) s.latencies.push({ seq: header.seq, ms: latency });
      $("timing").textContent = `frame ${header.frame} · ${header.width}x${header.height} ` +
        `${header.shading} · draw ${header.render_ms.toFixed(1)} ms · jpeg ${header.encode_ms.toFixed(1)} ms` +
        (header.compile_ms ? ` · compile ${header.compile_ms.toFixed(1)} ms` : "") +
        (latency != null ? ` · change→image ${latency.toFixed(1)} ms` : "");
    }).catch(() => {});  // superseded before it decoded
  }

  // -- controls -------------------------------------------------------------------------------

  const fmt = (v) => String(+(+v).toPrecision(5));

  // A labelled range slider with a number box; opts: label, id, min, max, step, value,
  // lo/hi (hard limits for typed values), onInput(value).
  function slider(parent, opts) {
    const row = el("div", "row");
    const label = el("label");
    label.textContent = opts.label;
    label.htmlFor = opts.id;
    label.title = opts.title || opts.label;
    const range = el("input");
    range.type = "range";
    range.id = opts.id;
    range.min = opts.min;
    range.max = opts.max;
    range.step = opts.step || (opts.max - opts.min) / 1000 || "any";
    range.value = opts.value;
    const num = el("input");
    num.type = "number";
    num.step = "any";
    num.id = opts.id + "-value";
    num.value = fmt(opts.value);
    if (opts.lo != null) num.min = opts.lo;
    if (opts.hi != null) num.max = opts.hi;
    range.addEventListener("input", () => { num.value = fmt(range.value); opts.onInput(+range.value); });
    num.addEventListener("change", () => {
      let v = parseFloat(num.value);
      if (!isFinite(v)) { num.value = fmt(range.value); return; }
      if (opts.lo != null) v = Math.max(opts.lo, v);
      if (opts.hi != null) v = Math.min(opts.hi, v);
      if (v < +range.min) range.min = v;
      if (v > +range.max) range.max = v;
      range.value = v;
      num.value = fmt(v);
      opts.onInput(v);
    });
    row.append(label, range, num);
    parent.append(row);
    return range;
  }

  // Three sliders for an RGB triple (or XYZ vector), edited in place in `values`.
  function triple(parent, id, labels, values, ranges, onChange, swatch, lo, hi) {
    const paint = () => {
      if (swatch) swatch.style.background =
        `rgb(${values.map((v) => Math.round(255 * Math.min(1, Math.max(0, v)))).join(",")})`;
    };
    labels.forEach((label, i) => {
      slider(parent, { label, id: `${id}-${label.toLowerCase()}`, min: ranges[i][0], max: ranges[i][1],
        value: values[i], lo, hi, onInput: (v) => { values[i] = v; paint(); onChange(); } });
    });
    paint();
  }

  function buildControls() {
    const r = init.ranges;
    const material = $("material");
    material.replaceChildren();
    for (const key of ["ka", "kd", "ks", "shininess"]) {
      slider(material, { label: key, id: key, min: r[key][0], max: r[key][1], value: state[key],
        lo: 0, onInput: (v) => { state[key] = v; send({ type: "set", [key]: v }); } });
    }
    $("ambient").replaceChildren();
    triple($("ambient"), "ambient", ["R", "G", "B"], state.ambient, [r.ambient, r.ambient, r.ambient],
      () => send({ type: "set", ambient: state.ambient }), $("ambient-swatch"), 0);
    $("background").replaceChildren();
    triple($("background"), "background", ["R", "G", "B"], state.background, [[0, 1], [0, 1], [0, 1]],
      () => send({ type: "set", background: state.background }), $("background-swatch"), 0, 1);
    buildLights();
    const select = $("shading");
    select.replaceChildren(...init.shadings.map((m) => { const o = el("option"); o.value = o.textContent = m; return o; }));
    select.value = state.shading;
  }

  function sendLights() { send({ type: "set", lights: state.lights }); }

  function buildLights() {
    const box = $("lights");
    box.replaceChildren();
    const r = init.ranges;
    state.lights.forEach((light, i) => {
      const h = el("h3");
      const swatch = el("span", "swatch");
      const remove = el("button");
      remove.type = "button";
      remove.textContent = "remove";
      remove.id = `light${i}-remove`;
      remove.addEventListener("click", () => { state.lights.splice(i, 1); buildLights(); sendLights(); });
      h.append(`Light ${i + 1}`, swatch, remove);
      box.append(h);
      triple(box, `light${i}`, ["X", "Y", "Z"], light.position, r.position, sendLights, null);
      const ir = [r.intensity, r.intensity, r.intensity];
      triple(box, `light${i}`, ["R", "G", "B"], light.intensity, ir, sendLights, swatch, 0);
    });
    $("add-light").disabled = state.lights.length >= init.limits.max_lights;
  }

  $("add-light").addEventListener("click", () => {
    if (state.lights.length >= init.limits.max_lights) return;
    const c = init.ranges.centre, rad = init.ranges.radius;
    const k = state.lights.length;
    state.lights.push({ position: [c[0] + rad * 2.5 * Math.cos(k), c[1] + rad * 2.5, c[2] + rad * 2.5 * Math.sin(k) + rad],
      intensity: [0.5, 0.5, 0.5] });
    buildLights();
    sendLights();
  });

  $("shading").addEventListener("change", (e) => {
    state.shading = e.target.value;
    send({ type: "set", shading: state.shading });
    const files = init.files[state.shading] || [];
    buildTabs();
    if (!files.includes(currentTab)) showTab(files[files.length - 1]);
  });

  // -- your uniforms ---------------------------------------------------------------------------

  const looksLikeColour = (name) => /colou?r|tint|albedo|rgb/i.test(name);

  function buildUniforms(list, unused) {
    const box = $("uniforms");
    box.replaceChildren();
    for (const u of list) {
      const h = el("h3");
      const type = el("span", "uniform-type");
      type.textContent = u.type + (u.array_length > 1 ? `[${u.array_length}]` : "");
      h.append(u.name, type);
      box.append(h);
      if (!u.supported) {
        const p = el("p", "hint");
        p.textContent = "no control for this type (float, int, bool and vec3 get one)";
        box.append(p);
        continue;
      }
      const setU = (v) => { uniformValues[u.name] = v; send({ type: "set", uniforms: { [u.name]: v } }); };
      const id = `u-${u.name}`;
      let v = uniformValues[u.name];
      if (u.type === "bool") {
        const row = el("div", "row");
        const label = el("label");
        label.textContent = "on";
        const box2 = el("input");
        box2.type = "checkbox";
        box2.id = id;
        box2.checked = v != null ? !!v : !!u.default;
        box2.addEventListener("change", () => setU(box2.checked));
        label.htmlFor = id;
        row.append(label, box2);
        box.append(row);
      } else if (u.type === "vec3") {
        const values = Array.isArray(v) ? v.slice() : (Array.isArray(u.default) ? u.default.slice() : [0, 0, 0]);
        const colour = vec3AsColour[u.name] ?? looksLikeColour(u.name);
        const toggle = el("button", "toggle");
        toggle.type = "button";
        toggle.id = `${id}-as`;
        toggle.textContent = colour ? "as vector" : "as colour";
        toggle.addEventListener("click", () => { vec3AsColour[u.name] = !colour; uniformValues[u.name] = values; buildUniforms(list, unused); });
        h.append(toggle);
        if (colour) {
          const swatch = el("span", "swatch");
          h.insertBefore(swatch, toggle);
          triple(box, id, ["R", "G", "B"], values, [[0, 1], [0, 1], [0, 1]], () => setU(values), swatch, 0);
        } else {
          const span = Math.max(1, ...values.map((x) => 2 * Math.abs(x)));
          triple(box, id, ["X", "Y", "Z"], values, [[-span, span], [-span, span], [-span, span]], () => setU(values), null);
        }
      } else {
        const value = typeof v === "number" ? v : (typeof u.default === "number" ? u.default : 0);
        const lo = Math.min(0, 2 * value), hi = Math.max(u.type === "int" ? 10 : 1, 2 * value);
        slider(box, { label: "value", id, min: lo, max: hi, step: u.type === "int" ? 1 : undefined,
          value, onInput: (x) => setU(u.type === "int" ? Math.round(x) : x) });
      }
    }
    for (const name of unused || []) {
      const p = el("p", "hint");
      p.textContent = `${name} is declared but not used, so the compiler removed it: use it to get a control.`;
      box.append(p);
    }
    $("uniforms-hint").hidden = list.length > 0;
  }

  // -- the camera -----------------------------------------------------------------------------

  const add = (a, b) => a.map((x, i) => x + b[i]);
  const sub = (a, b) => a.map((x, i) => x - b[i]);
  const mul = (a, s) => a.map((x) => x * s);
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => Math.sqrt(dot(a, a));
  const unit = (a) => mul(a, 1 / (norm(a) || 1));
  // Rodrigues: `v` turned by `angle` about the unit `axis`.
  const rotate = (v, axis, angle) => {
    const c = Math.cos(angle), s = Math.sin(angle);
    return add(add(mul(v, c), mul(cross(axis, v), s)), mul(axis, dot(axis, v) * (1 - c)));
  };

  function basis(cam) {
    const offset = sub(cam.eye, cam.target);
    const forward = unit(mul(offset, -1));
    const right = unit(cross(forward, cam.up));
    return { offset, forward, right, up: cross(right, forward) };
  }

  // Turn the camera about the target: horizontal drags about its up, vertical about its right
  // (the up vector turns with it, so the view never degenerates at the poles).
  function orbit(dx, dy) {
    const cam = state.camera;
    let { offset, right, up } = basis(cam);
    const yaw = -dx * 0.008, pitch = -dy * 0.008;
    offset = rotate(offset, up, yaw);
    right = rotate(right, up, yaw);
    offset = rotate(offset, right, pitch);
    up = rotate(up, right, pitch);
    cam.eye = add(cam.target, offset);
    cam.up = up;
  }

  // Move eye and target together so the point under the cursor follows it.
  function pan(dx, dy) {
    const cam = state.camera;
    const { offset, right, up } = basis(cam);
    const perPixel = 2 * norm(offset) * Math.tan((cam.fov_y * Math.PI) / 360) / (view.clientHeight || cam.height);
    const move = add(mul(right, -dx * perPixel), mul(up, dy * perPixel));
    cam.eye = add(cam.eye, move);
    cam.target = add(cam.target, move);
  }

  function zoom(deltaY) {
    const cam = state.camera;
    const offset = sub(cam.eye, cam.target);
    const d = Math.max(norm(offset) * Math.exp(deltaY * 0.0015), init.ranges.radius * 1e-3);
    cam.eye = add(cam.target, mul(unit(offset), d));
  }

  let cameraQueued = false;
  function sendCamera() {
    if (cameraQueued) return;
    cameraQueued = true;
    requestAnimationFrame(() => {
      cameraQueued = false;
      const { eye, target, up } = state.camera;
      send({ type: "set", camera: { eye, target, up } });
    });
  }

  let drag = null;
  frame.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 1 || e.button === 2 };
    frame.setPointerCapture(e.pointerId);
    frame.classList.add("dragging");
    e.preventDefault();
  });
  frame.addEventListener("pointermove", (e) => {
    if (!drag || !state) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) pan(dx, dy); else orbit(dx, dy);
    sendCamera();
  });
  const endDrag = () => { drag = null; frame.classList.remove("dragging"); };
  frame.addEventListener("pointerup", endDrag);
  frame.addEventListener("pointercancel", endDrag);
  frame.addEventListener("contextmenu", (e) => e.preventDefault());
  frame.addEventListener("wheel", (e) => { e.preventDefault(); if (state) { zoom(e.deltaY); sendCamera(); } }, { passive: false });
  frame.addEventListener("dblclick", () => {
    if (!state) return;
    const c = init.initial_camera;
    Object.assign(state.camera, { eye: c.eye.slice(), target: c.target.slice(), up: c.up.slice() });
    sendCamera();
  });

  // -- the editor -----------------------------------------------------------------------------

  function buildTabs() {
    const tabs = $("tabs");
    tabs.replaceChildren();
    for (const file of init.files[state.shading] || []) {
      const b = el("button");
      b.type = "button";
      b.textContent = file;
      b.dataset.file = file;
      b.setAttribute("role", "tab");
      if (file === currentTab) b.classList.add("active");
      if (error && error.file === file) b.classList.add("has-error");
      b.addEventListener("click", () => showTab(file));
      tabs.append(b);
    }
  }

  function showTab(file) {
    if (!(file in sources)) return;
    if (currentTab) scrollPos[currentTab] = ta.scrollTop;
    currentTab = file;
    ta.value = sources[file];
    ta.scrollTop = scrollPos[file] || 0;
    buildTabs();
    drawGutter();
  }

  let gutterKey = "";
  function drawGutter() {
    const lines = ta.value.split("\n").length;
    const errLine = error && error.file === currentTab ? error.line : null;
    const key = `${lines}:${errLine}`;
    if (key !== gutterKey) {
      gutterKey = key;
      const parts = [];
      for (let i = 1; i <= lines; i++) {
        if (i === errLine) {
          const s = el("span", "error-line");
          s.textContent = String(i);
          parts.push(s, "\n");
        } else parts.push(`${i}\n`);
      }
      gutter.replaceChildren(...parts);
    }
    placeMark();
  }

  function placeMark() {
    gutter.scrollTop = ta.scrollTop;
    const errLine = error && error.file === currentTab ? error.line : null;
    mark.hidden = !errLine;
    if (errLine) mark.style.top = `${PAD + (errLine - 1) * LINE - ta.scrollTop}px`;
  }

  ta.addEventListener("scroll", placeMark);
  ta.addEventListener("input", () => {
    const file = currentTab;
    sources[file] = ta.value;
    drawGutter();
    clearTimeout(sendTimers[file]);
    sendTimers[file] = setTimeout(() => sendSource(file), SOURCE_DEBOUNCE_MS);
  });
  ta.addEventListener("keydown", (e) => {
    if (e.key === "Tab" && !e.ctrlKey && !e.altKey && !e.metaKey) {
      e.preventDefault();
      if (!document.execCommand("insertText", false, "    ")) {
        ta.setRangeText("    ", ta.selectionStart, ta.selectionEnd, "end");
        ta.dispatchEvent(new Event("input"));
      }
    }
  });

  function sendSource(file) {
    const bytes = new Blob([sources[file]]).size;
    if (bytes > init.limits.max_source_bytes) {
      notice(`${file}: ${bytes} bytes, the limit is ${init.limits.max_source_bytes}; not sent`);
      return;
    }
    $("compile-status").textContent = `compiling ${file}…`;
    send({ type: "source", file, text: sources[file] });
  }

  function showError(err) {
    error = T.error = err;
    const box = $("error");
    box.textContent = err.text;
    box.hidden = false;
    $("stale").hidden = false;
    $("compile-status").textContent = "not compiled: the image keeps the last good shaders";
    buildTabs();
    drawGutter();
  }

  function clearError() {
    error = T.error = null;
    $("error").hidden = true;
    $("stale").hidden = true;
    $("compile-status").textContent = "compiled";
    buildTabs();
    drawGutter();
  }

  $("error").addEventListener("click", () => {
    if (!error || !error.file) return;
    showTab(error.file);
    if (error.line) {
      const lines = ta.value.split("\n");
      const at = lines.slice(0, error.line - 1).reduce((n, l) => n + l.length + 1, 0);
      ta.focus();
      ta.setSelectionRange(at, at + (lines[error.line - 1] || "").length);
      ta.scrollTop = Math.max(0, (error.line - 6) * LINE);
      placeMark();
    }
  });

  // -- start ----------------------------------------------------------------------------------

  function onInit(msg) {
    init = msg;
    state = msg.state;
    sources = { ...msg.sources };
    uniformValues = { ...(msg.state.uniforms || {}) };
    buildControls();
    buildUniforms(msg.uniforms || [], msg.unused || []);
    const files = init.files[state.shading] || Object.keys(sources);
    currentTab = null;
    showTab(files[files.length - 1]);
    if (msg.error) showError(msg.error); else clearError();
    T.ready = true;
  }

  connect();
})();
