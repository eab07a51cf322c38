// glphong tweak: the page. One WebSocket to the server (see glphong/tweak/protocol.py):
// JSON messages out, JSON and binary frames (4-byte header length, JSON header, JPEG) in.
// The server holds the one state of the session: this page sends its own changes and applies
// the changes other pages make (state, source, modes messages), so every page shows the same.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const el = (tag, cls) => { const e = document.createElement(tag); if (cls) e.className = cls; return e; };
  const SOURCE_DEBOUNCE_MS = 120;

  const view = $("view"), frame = $("frame");

  // What tests and the benchmark read: frames shown, latencies (ms from sending a change to
  // its image decoded), the last frame header, the current error, the editor.
  const T = window.glphongTweak = {
    ready: false, stats: { frames: 0, latencies: [], lastSeq: null, lastHeader: null },
    error: null, compiled: 0, send: null, editor: null, received: { state: 0, source: 0, modes: 0 },
  };

  let ws = null, seq = 0, init = null, state = null, error = null, warnings = [];
  let sources = {}, uniformValues = {}, vec3AsColour = {}, uniformList = [], unusedList = [];
  let frameUniforms = [];
  let objects = [];  // the scene's objects as init listed them, their materials kept up to date
  const sentAt = new Map(), sendTimers = {}, liveUrls = [];
  // [node, () => void]: set a control from `state` after another page changed it (while its
  // node is on the page).
  let refreshers = [];
  const refresh = () => {
    refreshers = refreshers.filter(([node]) => node.isConnected);
    for (const [, f] of refreshers) f();
  };

  // -- connection -----------------------------------------------------------------------------

  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const token = new URLSearchParams(location.search).get("token");
    ws = new WebSocket(`${proto}//${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : ""));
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
        warnings = msg.warnings || [];
        frameUniforms = msg.frame_uniforms || [];
        clearError();
        buildUniforms(msg.uniforms, msg.unused);
        break;
      case "shader_error": showError(msg); break;
      case "error": notice(msg.message); break;
      case "state": T.received.state++; onState(msg.state); break;
      case "source": T.received.source++; onSource(msg.file, msg.text); break;
      case "modes": T.received.modes++; onModes(msg); break;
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

  const ms = (v) => v.toFixed(1).padStart(6, "\u2007");  // figure spaces: the line keeps its width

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
      $("timing-frame").textContent = `frame ${String(header.frame).padStart(5, "\u2007")} · ${header.width}x${header.height} ${header.shading}`;
      $("timing-draw").textContent = `draw ${ms(header.render_ms)} ms`;
      $("timing-jpeg").textContent = `jpeg ${ms(header.encode_ms)} ms`;
      $("timing-compile").textContent = header.compile_ms ? `compile ${ms(header.compile_ms)} ms` : "";
      if (latency != null) $("timing-latency").textContent = `change→image ${ms(latency)} ms`;
    }).catch(() => {});  // superseded before it decoded
  }

  // -- controls -------------------------------------------------------------------------------

  // At most 5 significant digits and never an exponent: the number boxes stay readable.
  const fmt = (v) => {
    const x = +v;
    if (Math.abs(x) < 5e-5) return "0";
    return Math.abs(x) >= 1e5 ? x.toFixed(0) : String(+x.toPrecision(5));
  };

  // A labelled range slider with a number box; opts: label, id, min, max, step, get() (the
  // value in `state`, read again after another page's change), lo/hi (hard limits for
  // typed values), onInput(value).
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
    const num = el("input");
    num.type = "number";
    num.step = "any";
    num.id = opts.id + "-value";
    if (opts.lo != null) num.min = opts.lo;
    if (opts.hi != null) num.max = opts.hi;
    const show = (v) => {
      if (v < +range.min) range.min = v;
      if (v > +range.max) range.max = v;
      range.value = v;
      num.value = fmt(v);
    };
    show(opts.get());
    range.addEventListener("input", () => { num.value = fmt(range.value); opts.onInput(+range.value); });
    num.addEventListener("change", () => {
      let v = parseFloat(num.value);
      if (!isFinite(v)) { num.value = fmt(range.value); return; }
      if (opts.lo != null) v = Math.max(opts.lo, v);
      if (opts.hi != null) v = Math.min(opts.hi, v);
      show(v);
      opts.onInput(v);
    });
    row.append(label, range, num);
    parent.append(row);
    refreshers.push([range, () => { if (document.activeElement !== num) show(opts.get()); }]);
    return range;
  }

  // Three sliders for an RGB triple (or XYZ vector) `get()` returns, edited in place.
  function triple(parent, id, labels, get, ranges, onChange, swatch, lo, hi) {
    const paint = () => {
      if (swatch) swatch.style.background =
        `rgb(${get().map((v) => Math.round(255 * Math.min(1, Math.max(0, v)))).join(",")})`;
    };
    labels.forEach((label, i) => {
      slider(parent, { label, id: `${id}-${label.toLowerCase()}`, min: ranges[i][0], max: ranges[i][1],
        get: () => get()[i], lo, hi, onInput: (v) => { get()[i] = v; paint(); onChange(); } });
    });
    paint();
    if (swatch) refreshers.push([swatch, paint]);
  }

  function buildControls() {
    refreshers = [];
    const r = init.ranges;
    const material = $("material");
    material.replaceChildren();
    for (const key of ["ka", "kd", "ks", "shininess"]) {
      slider(material, { label: key, id: key, min: r[key][0], max: r[key][1], get: () => state[key],
        lo: 0, onInput: (v) => { state[key] = v; setMaterial({ [key]: v }); } });
    }
    $("color").replaceChildren();
    triple($("color"), "color", ["R", "G", "B"], () => state.color, [[0, 1], [0, 1], [0, 1]],
      () => setMaterial({ color: state.color.slice() }), $("color-swatch"), 0, 1);
    $("emissive").replaceChildren();
    triple($("emissive"), "emissive", ["R", "G", "B"], () => state.emissive, [[0, 1], [0, 1], [0, 1]],
      () => setMaterial({ emissive: state.emissive.slice() }), $("emissive-swatch"), 0, 1);
    buildAlpha();
    buildObjects();
    $("ambient").replaceChildren();
    triple($("ambient"), "ambient", ["R", "G", "B"], () => state.ambient, [r.ambient, r.ambient, r.ambient],
      () => send({ type: "set", ambient: state.ambient }), $("ambient-swatch"), 0);
    $("background").replaceChildren();
    triple($("background"), "background", ["R", "G", "B"], () => state.background, [[0, 1], [0, 1], [0, 1]],
      () => send({ type: "set", background: state.background }), $("background-swatch"), 0, 1);
    buildLights();
    buildModes();
    showPlaying();
  }

  // -- objects --------------------------------------------------------------------------------

  const MATERIAL_KEYS = ["ka", "kd", "ks", "shininess", "color", "emissive", "opacity", "alpha_mode", "alpha_cutoff"];
  const copyMaterial = (from, to) => {
    for (const k of MATERIAL_KEYS) to[k] = Array.isArray(from[k]) ? from[k].slice() : from[k];
  };

  // Opacity and its cut-off (sliders), the alpha mode (opaque, mask, blend).
  function buildAlpha() {
    const box = $("alpha");
    box.replaceChildren();
    slider(box, { label: "opacity", id: "opacity", min: 0, max: 1, get: () => state.opacity, lo: 0, hi: 1,
      onInput: (v) => { state.opacity = v; setMaterial({ opacity: v }); } });
    const row = el("div", "row");
    const label = el("label");
    label.textContent = "mode";
    label.title = "alpha mode: opaque, mask (cut out below the cutoff) or blend";
    label.htmlFor = "alpha-mode";
    const select = el("select");
    select.id = "alpha-mode";
    for (const m of ["opaque", "mask", "blend"]) { const o = el("option"); o.value = o.textContent = m; select.append(o); }
    select.value = state.alpha_mode;
    select.addEventListener("change", () => { state.alpha_mode = select.value; setMaterial({ alpha_mode: select.value }); });
    refreshers.push([select, () => { select.value = state.alpha_mode; }]);
    row.append(label, select);
    box.append(row);
    slider(box, { label: "cutoff", id: "alpha-cutoff", title: "alpha cutoff (mask mode)", min: 0, max: 1,
      get: () => state.alpha_cutoff, lo: 0, hi: 1,
      onInput: (v) => { state.alpha_cutoff = v; setMaterial({ alpha_cutoff: v }); } });
  }

  // The selected object's maps: which it has, their sizes, a thumbnail of each.
  const MAP_LABELS = {
    texture: "base colour",
    normal_texture: "normal map",
    emissive_texture: "emissive map",
    specular_texture: "specular map",
    shininess_texture: "shininess map",
  };
  function buildMaps() {
    const box = $("maps");
    box.replaceChildren();
    const o = objects[state.object];
    const maps = (o && o.maps) || {};
    for (const [name, label] of Object.entries(MAP_LABELS)) {
      const row = el("div", "map");
      row.id = `map-${name}`;
      const text = el("span");
      const size = maps[name];
      text.textContent = size ? `${label} ${size[0]}x${size[1]}` : `${label}: none`;
      if (!size) row.classList.add("absent");
      row.append(text);
      if (size) {
        const img = el("img", "thumb");
        const token = new URLSearchParams(location.search).get("token");
        img.src = `/map/${state.object}/${name}.png` + (token ? `?token=${encodeURIComponent(token)}` : "");
        img.alt = `${label} of ${o.name}`;
        row.prepend(img);
      }
      box.append(row);
    }
  }

  // Material changes go to the selected object only (the message names it).
  function setMaterial(fields) {
    Object.assign(objects[state.object].material, fields);
    send({ type: "set", object: state.object, ...fields });
  }

  const count = (n) => n.toLocaleString("en-US");

  function buildObjects() {
    const list = $("objects");
    list.replaceChildren();
    objects.forEach((o, i) => {
      const b = el("button", "object");
      b.type = "button";
      b.id = `object${i}`;
      b.dataset.index = i;
      b.setAttribute("role", "option");
      const name = el("span", "object-name");
      name.textContent = o.name;
      const size = el("span", "object-size");
      size.textContent = `${count(o.triangles)} tri`;
      b.title = `${o.name}: ${count(o.vertices)} vertices, ${count(o.triangles)} triangles` +
        (o.texture ? `, textured (${o.texture[0]}x${o.texture[1]} texels)` : "");
      const badge = el("span", o.texture ? "badge" : "");
      if (o.texture) { badge.textContent = "texture"; badge.classList.add("textured"); }
      b.append(name, badge, size);
      b.addEventListener("click", () => selectObject(i));
      list.append(b);
    });
    $("objects-count").textContent = objects.length > 1 ? `${objects.length}` : "";
    showSelected();
  }

  function showSelected() {
    for (const b of $("objects").children) {
      const on = +b.dataset.index === state.object;
      b.classList.toggle("selected", on);
      b.setAttribute("aria-selected", on ? "true" : "false");
    }
    const o = objects[state.object];
    $("material-of").textContent = o ? o.name : "";
    buildMaps();
    const hint = $("color-hint");
    hint.hidden = !o || !(o.vertex_colors || o.texture);
    if (o && o.vertex_colors) hint.textContent = "this mesh has vertex colours: they take the colour's place";
    else if (o && o.texture) hint.textContent = "the texture is multiplied by this colour";
  }

  function selectObject(i) {
    if (i === state.object || !objects[i]) return;
    state.object = i;
    copyMaterial(objects[i].material, state);
    send({ type: "set", object: i });
    showSelected();
    refresh();
  }

  function buildModes() {
    const select = $("shading");
    select.replaceChildren(...init.shadings.map((m) => { const o = el("option"); o.value = o.textContent = m; return o; }));
    select.value = state.shading;
  }

  function sendLights() { send({ type: "set", lights: state.lights }); }

  // A light's direction as yaw (degrees about +y, 0 along -z, 90 along +x) and pitch (degrees
  // above the horizontal), and back.
  const DEG = Math.PI / 180;
  const yawPitch = (d) => {
    const u = unit(d);
    return [Math.atan2(u[0], -u[2]) / DEG, Math.asin(Math.max(-1, Math.min(1, u[1]))) / DEG];
  };
  const fromYawPitch = (yaw, pitch) => [Math.cos(pitch * DEG) * Math.sin(yaw * DEG), Math.sin(pitch * DEG),
    -Math.cos(pitch * DEG) * Math.cos(yaw * DEG)];

  function checkbox(parent, id, label, get, onChange) {
    const row = el("div", "row");
    const l = el("label");
    l.textContent = label;
    l.htmlFor = id;
    const box = el("input");
    box.type = "checkbox";
    box.id = id;
    box.checked = !!get();
    box.addEventListener("change", () => onChange(box.checked));
    refreshers.push([box, () => { box.checked = !!get(); }]);
    row.append(l, box);
    parent.append(row);
  }

  let lightsShown = -1, lightKinds = "";
  const kinds = () => state.lights.map((x) => x.type || "point").join(",");
  function buildLights() {
    const box = $("lights");
    box.replaceChildren();
    const r = init.ranges;
    lightsShown = state.lights.length;
    lightKinds = kinds();
    state.lights.forEach((light, i) => {
      const kind = light.type || "point";
      const h = el("h3");
      const swatch = el("span", "swatch");
      const remove = el("button");
      remove.type = "button";
      remove.textContent = "remove";
      remove.id = `light${i}-remove`;
      remove.addEventListener("click", () => { state.lights.splice(i, 1); buildLights(); sendLights(); });
      const what = el("span", "light-kind");
      what.textContent = kind;
      what.id = `light${i}-kind`;
      h.append(`Light ${i + 1}`, what, swatch, remove);
      box.append(h);
      if (kind !== "directional")
        triple(box, `light${i}`, ["X", "Y", "Z"], () => state.lights[i].position, r.position, sendLights, null);
      if (kind !== "point") {
        const dir = () => yawPitch(state.lights[i].direction);
        slider(box, { label: "yaw", id: `light${i}-yaw`, title: "direction: degrees about the world's y axis (0: along -z, 90: along +x)",
          min: -180, max: 180, step: 0.5, lo: -180, hi: 180, get: () => dir()[0],
          onInput: (v) => { state.lights[i].direction = fromYawPitch(v, dir()[1]); sendLights(); } });
        slider(box, { label: "pitch", id: `light${i}-pitch`, title: "direction: degrees above the world's x-z plane (-90: straight down -y)",
          min: -90, max: 90, step: 0.5, lo: -90, hi: 90, get: () => dir()[1],
          onInput: (v) => { state.lights[i].direction = fromYawPitch(dir()[0], v); sendLights(); } });
      }
      if (kind === "spot") {
        // Half-angles in degrees, inner < outer: a value that breaks it is refused here.
        const cone = (key, label) => slider(box, { label, id: `light${i}-${key.replace("_", "-")}`,
          title: `${label} cone, half-angle in degrees`, min: 0, max: 90, step: 0.5, lo: 0, hi: 90,
          get: () => state.lights[i][key],
          onInput: (v) => {
            const x = state.lights[i];
            const inner = key === "inner_cone" ? v : x.inner_cone, outer = key === "outer_cone" ? v : x.outer_cone;
            if (!(inner < outer)) {
              notice(`light ${i + 1}: the inner cone must be less than the outer cone (${fmt(outer)} degrees), got ${fmt(inner)}`);
              const typed = document.activeElement;
              if (typed && typed.type === "number") typed.blur();  // so that it shows the value kept
              refresh();
              return;
            }
            x[key] = v;
            sendLights();
          } });
        cone("inner_cone", "inner");
        cone("outer_cone", "outer");
      }
      const ir = [r.intensity, r.intensity, r.intensity];
      triple(box, `light${i}`, ["R", "G", "B"], () => state.lights[i].intensity, ir, sendLights, swatch, 0);
      checkbox(box, `light${i}-shadow`, "shadow", () => state.lights[i].shadow,
        (on) => { state.lights[i].shadow = on; sendLights(); });
    });
    $("add-light").disabled = $("add-spot").disabled = state.lights.length >= init.limits.max_lights;
  }

  function addLight(kind) {
    if (state.lights.length >= init.limits.max_lights) return;
    const c = init.ranges.centre, rad = init.ranges.radius;
    const k = state.lights.length;
    const position = [c[0] + rad * 2.5 * Math.cos(k), c[1] + rad * 2.5, c[2] + rad * 2.5 * Math.sin(k) + rad];
    const light = { type: kind, position, intensity: [0.5, 0.5, 0.5], shadow: false };
    if (kind === "spot") Object.assign(light, { direction: sub(c, position), inner_cone: 15, outer_cone: 30 });
    state.lights.push(light);
    buildLights();
    sendLights();
  }
  $("add-light").addEventListener("click", () => addLight("point"));
  $("add-spot").addEventListener("click", () => addLight("spot"));

  $("shading").addEventListener("change", (e) => {
    state.shading = e.target.value;
    send({ type: "set", shading: state.shading });
    showMode();
  });

  // A copy of the mode shown, under the name typed: the server answers with "modes".
  function newMode() {
    const input = $("new-mode-name");
    const name = input.value.trim();
    if (!/^[A-Za-z_][A-Za-z0-9_]{0,31}$/.test(name)) {
      notice("a mode name: a letter or _, then letters, digits or _ (at most 32)");
      return;
    }
    if (init.shadings.includes(name)) { notice(`there is already a mode ${name}`); return; }
    send({ type: "new_mode", name, from: state.shading });
    input.value = "";
  }
  $("new-mode").addEventListener("click", newMode);
  $("new-mode-name").addEventListener("keydown", (e) => { if (e.key === "Enter") newMode(); });

  // -- another page's changes -------------------------------------------------------------------

  function onState(next) {
    const modeChanged = next.shading !== state.shading;
    const lightsChanged = next.lights.length !== lightsShown ||
      next.lights.map((x) => x.type || "point").join(",") !== lightKinds;
    const objectChanged = next.object !== state.object;
    state = next;
    const o = objects[next.object];
    if (o) copyMaterial(next, o.material);
    if (objectChanged) showSelected();
    uniformValues = { ...(next.uniforms || {}) };
    if (lightsChanged) buildLights();
    refresh();
    if (modeChanged) { buildModes(); showMode(); }
    showPlaying();
  }

  function onSource(file, text) {
    sources[file] = text;
    clearTimeout(sendTimers[file]);  // the server's text wins over an edit not yet sent
    editor.setText(file, text);
  }

  function onModes(msg) {
    init.shadings = msg.shadings;
    init.files = msg.files;
    for (const [file, text] of Object.entries(msg.sources || {})) {
      sources[file] = text;
      editor.open(file, text);
    }
    buildModes();
    buildTabs();
  }

  // -- u_time, u_mouse -----------------------------------------------------------------------------

  function showPlaying() {
    const playing = state && state.time && state.time.playing;
    $("play").textContent = playing ? "\u275a\u275a u_time" : "\u25b6 u_time";
    $("play").setAttribute("aria-pressed", playing ? "true" : "false");
  }
  $("play").addEventListener("click", () => {
    state.time.playing = !state.time.playing;
    send({ type: "set", playing: state.time.playing });
    showPlaying();
  });
  $("time-reset").addEventListener("click", () => send({ type: "set", time: 0 }));

  let mouseQueued = null;
  frame.addEventListener("pointermove", (e) => {
    if (!frameUniforms.includes("u_mouse") || drag || !view.naturalWidth) return;
    const box = view.getBoundingClientRect();
    const x = (e.clientX - box.left) * view.naturalWidth / box.width;
    const y = (box.bottom - e.clientY) * view.naturalHeight / box.height;
    if (mouseQueued) { mouseQueued = [x, y]; return; }
    mouseQueued = [x, y];
    requestAnimationFrame(() => { const m = mouseQueued; mouseQueued = null; state.mouse = m; send({ type: "set", mouse: m }); });
  });

  // -- your uniforms ---------------------------------------------------------------------------

  const looksLikeColour = (name) => /colou?r|tint|albedo|rgb/i.test(name);

  function buildUniforms(list, unused) {
    uniformList = list;
    unusedList = unused;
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
      const setU = (v) => { uniformValues[u.name] = v; state.uniforms = uniformValues; send({ type: "set", uniforms: { [u.name]: v } }); };
      const id = `u-${u.name}`;
      const v = uniformValues[u.name];
      if (u.type === "bool") {
        const row = el("div", "row");
        const label = el("label");
        label.textContent = "on";
        const box2 = el("input");
        box2.type = "checkbox";
        box2.id = id;
        box2.checked = v != null ? !!v : !!u.default;
        box2.addEventListener("change", () => setU(box2.checked));
        refreshers.push([box2, () => { if (u.name in uniformValues) box2.checked = !!uniformValues[u.name]; }]);
        label.htmlFor = id;
        row.append(label, box2);
        box.append(row);
      } else if (u.type === "vec3") {
        if (!Array.isArray(v)) uniformValues[u.name] = Array.isArray(u.default) ? u.default.slice() : [0, 0, 0];
        const values = () => { if (!Array.isArray(uniformValues[u.name])) uniformValues[u.name] = [0, 0, 0]; return uniformValues[u.name]; };
        const colour = vec3AsColour[u.name] ?? looksLikeColour(u.name);
        const toggle = el("button", "toggle");
        toggle.type = "button";
        toggle.id = `${id}-as`;
        toggle.textContent = colour ? "as vector" : "as colour";
        toggle.addEventListener("click", () => { vec3AsColour[u.name] = !colour; buildUniforms(uniformList, unusedList); });
        h.append(toggle);
        if (colour) {
          const swatch = el("span", "swatch");
          h.insertBefore(swatch, toggle);
          triple(box, id, ["R", "G", "B"], values, [[0, 1], [0, 1], [0, 1]], () => setU(values()), swatch, 0);
        } else {
          const span = Math.max(1, ...values().map((x) => 2 * Math.abs(x)));
          triple(box, id, ["X", "Y", "Z"], values, [[-span, span], [-span, span], [-span, span]], () => setU(values()), null);
        }
      } else {
        const value = typeof v === "number" ? v : (typeof u.default === "number" ? u.default : 0);
        const lo = Math.min(0, 2 * value), hi = Math.max(u.type === "int" ? 10 : 1, 2 * value);
        slider(box, { label: "value", id, min: lo, max: hi, step: u.type === "int" ? 1 : undefined,
          get: () => (typeof uniformValues[u.name] === "number" ? uniformValues[u.name] : value),
          onInput: (x) => setU(u.type === "int" ? Math.round(x) : x) });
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

  const editor = T.editor = window.GlphongEditor.create($("editor"), {
    onChange: (file, text) => {
      sources[file] = text;
      clearTimeout(sendTimers[file]);
      sendTimers[file] = setTimeout(() => sendSource(file), SOURCE_DEBOUNCE_MS);
    },
  });

  const modeTabs = () => (init.files[state.shading] || []);

  function buildTabs() {
    const tabs = $("tabs");
    tabs.replaceChildren();
    const bad = new Set(((error && error.diagnostics) || []).filter((d) => d.severity === "error").map((d) => d.file));
    if (error && error.file) bad.add(error.file);
    for (const file of modeTabs()) {
      const b = el("button");
      b.type = "button";
      b.textContent = file;
      b.dataset.file = file;
      b.setAttribute("role", "tab");
      if (file === editor.current) b.classList.add("active");
      if (bad.has(file)) b.classList.add("has-error");
      b.addEventListener("click", () => showTab(file));
      tabs.append(b);
    }
  }

  function showTab(file) {
    if (!(file in sources)) return;
    editor.open(file, sources[file]);
    editor.show(file);
    buildTabs();
  }

  function showMode() {
    const files = modeTabs();
    if (!files.includes(editor.current)) showTab(files[files.length - 1]);
    else buildTabs();
  }

  function sendSource(file) {
    const bytes = new Blob([sources[file]]).size;
    if (bytes > init.limits.max_source_bytes) {
      notice(`${file}: ${bytes} bytes, the limit is ${init.limits.max_source_bytes}; not sent`);
      return;
    }
    $("compile-status").textContent = `compiling ${file}…`;
    send({ type: "source", file, text: sources[file] });
  }

  // Compile messages at their lines: the error's, the driver's others, the link warnings.
  function showDiagnostics() {
    const byFile = {};
    const add = (d) => { if (d.file && d.line) (byFile[d.file] = byFile[d.file] || []).push(d); };
    if (error) {
      const list = error.diagnostics || [];
      list.forEach(add);
      if (error.file && error.line && !list.some((d) => d.file === error.file && d.line === error.line))
        add({ file: error.file, line: error.line, severity: "error", message: error.message });
    } else warnings.forEach(add);
    editor.setDiagnostics(byFile);
  }

  function showError(err) {
    error = T.error = err;
    const box = $("error");
    box.textContent = err.text;
    box.classList.toggle("limit", !!err.limit);
    box.hidden = false;
    $("stale").hidden = false;
    $("stale").textContent = err.limit ? `${err.limit} limit hit — the image keeps the last good program`
      : "compile error — the image keeps the last good shaders";
    $("compile-status").textContent = err.limit ? "stopped: the image keeps the last good program"
      : "not compiled: the image keeps the last good shaders";
    buildTabs();
    showDiagnostics();
  }

  function clearError() {
    error = T.error = null;
    $("error").hidden = true;
    $("stale").hidden = true;
    $("compile-status").textContent = warnings.length ? `compiled, ${warnings.length} warning(s)` : "compiled";
    buildTabs();
    showDiagnostics();
  }

  $("error").addEventListener("click", () => {
    if (!error || !error.file) return;
    showTab(error.file);
    if (error.line) editor.goToLine(error.line);
  });

  // -- start ----------------------------------------------------------------------------------

  function onInit(msg) {
    init = msg;
    state = msg.state;
    objects = msg.objects || [];
    sources = { ...msg.sources };
    uniformValues = { ...(msg.state.uniforms || {}) };
    warnings = msg.warnings || [];
    frameUniforms = msg.frame_uniforms || [];
    for (const [file, text] of Object.entries(sources)) editor.open(file, text);
    buildControls();
    buildUniforms(msg.uniforms || [], msg.unused || []);
    const files = modeTabs();
    showTab(files[files.length - 1]);
    if (msg.error) showError(msg.error); else clearError();
    T.ready = true;
  }

  connect();
})();
