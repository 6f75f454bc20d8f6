/* bridge web console: the page's logic. Plain JavaScript: no dependencies, no build step.
 *
 * The steering math stays in Python. The virtual ball sends pointer positions in its own viewport,
 * {"cmd": "ball", "phase": "down" | "move" | "up", "px", "py", "width", "height"} (CSS pixels, y down);
 * the daemon normalizes them (bridge.rotation.balls.viewport_to_ball) and runs them through the same
 * arcball/trackball/rate/euler mapping as the physical trackball. The drawing here (the sphere, the
 * gauges, the plot) only rotates vectors for display.
 *
 * Message flow (docs/web.md): hello -> state; telemetry records stream in; every other message is a
 * control message; replies carry the message's id (and every refusal comes back).
 */
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  const DEG = Math.PI / 180;
  const NUDGE = 0.02; // ball units per arrow key (about 2.3 degrees with the arcball); Shift: x5
  const PLOT_S = 30;
  const PING_EVERY_MS = 2000;
  const TEXT_MS = 100;
  const PLOT_MS = 200;
  const MOVE_MS = 4; // at most one ball move per 4 ms (250 a second); the newest position wins
  const RAW = "onpointerrawupdate" in window;
  const C = {
    target: "#e8912d", goal: "#3b82f6", present: "#16a34a", pan: "#2563eb", tilt: "#9333ea",
    grid: "#d8dde3", ink: "#1f2933", muted: "#6b7280", limit: "#86efac", bad: "#dc2626",
  };

  const st = {
    ws: null,
    connected: false,
    client: null,
    keepaliveMs: 100,
    nextId: 1,
    pending: new Map(),
    rec: null,
    limits: null,
    home: null,
    presetKey: "",
    history: [],
    drag: null, // {pointerId, last: {px, py, width, height}, start, lastSent}
    keepaliveTimer: null,
    reconnectMs: 500,
    token: null,
    dirty: true, // the sphere and the gauges
    ballDirty: true,
    plotDirty: true,
    textDirty: false,
    viewKey: "",
    pings: [], // recent {rtt, offset} (s)
    noticeTimer: null,
  };

  // -- for scripts and tests: what the ball sent, and the page-to-daemon clock offset ----------------
  const ballLog = [];
  const api = {
    get client() { return st.client; },
    get connected() { return st.connected; },
    get record() { return st.rec; },
    get link() { return bestLink(); },
    ballLog,
    /** n pings one after another; resolves with the best (lowest round trip) {rtt_s, offset_s}. */
    calibrate(n) {
      return new Promise((resolve) => {
        let left = n;
        const one = () => {
          if (left-- <= 0 || !st.connected) { resolve(bestLink()); return; }
          ping(one);
        };
        st.pings = [];
        one();
      });
    },
  };
  window.bridgeConsole = api;

  // -- the connection ---------------------------------------------------------------------------------
  function readToken() {
    const m = /(?:^#|&)token=([^&]+)/.exec(location.hash);
    if (m) {
      sessionStorage.setItem("bridge-token", decodeURIComponent(m[1]));
      history.replaceState(null, "", location.pathname + location.search); // off the address bar
    }
    return sessionStorage.getItem("bridge-token");
  }

  function connect() {
    const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    st.ws = ws;
    setConnection("connecting", false);
    ws.onopen = () => ws.send(JSON.stringify({ cmd: "hello", token: st.token || null }));
    ws.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      handle(m);
    };
    ws.onclose = (ev) => {
      const was = st.connected;
      st.connected = false;
      st.ws = null;
      dropDrag();
      for (const cb of st.pending.values()) cb({ ok: false, error: "connection lost" });
      st.pending.clear();
      if (ev.code === 4401) {
        setConnection("needs its token", false);
        $("token-form").hidden = false;
        $("token-input").focus();
        return;
      }
      setConnection("disconnected, reconnecting", false);
      if (was) notice("connection lost: the page stopped steering", true);
      setTimeout(connect, st.reconnectMs);
      st.reconnectMs = Math.min(st.reconnectMs * 2, 5000);
    };
  }

  function send(msg) {
    if (!st.ws || st.ws.readyState !== WebSocket.OPEN) return false;
    st.ws.send(JSON.stringify(msg));
    return true;
  }

  /** A control message with an id; cb gets the reply (default: show a refusal). */
  function request(msg, cb) {
    if (!st.connected) { notice("not connected", true); return; }
    const id = st.nextId++;
    st.pending.set(id, cb || ((r) => { if (!r.ok) notice(r.error, true); }));
    send({ ...msg, id });
  }

  function handle(m) {
    if (m.type === "hello") {
      if (!m.ok) { notice(m.error, true); return; }
      st.connected = true;
      st.client = m.client;
      st.keepaliveMs = Math.max(5, m.keepalive_s * 1000);
      st.reconnectMs = 500;
      $("client").textContent = m.client;
      $("token-form").hidden = true;
      fillModes(m.modes);
      setConnection("connected", true);
      request({ cmd: "state" }, (r) => { if (r.ok) snapshot(r.state); });
      ping();
    } else if (m.type === "telemetry") {
      record(m.record);
    } else if (m.type === "reply") {
      const cb = m.id != null ? st.pending.get(m.id) : undefined;
      if (cb) { st.pending.delete(m.id); cb(m); return; }
      if (!m.ok) refused(m);
    } else if (m.type === "pong") {
      const cb = st.pending.get(m.id);
      if (cb) { st.pending.delete(m.id); cb(m); }
    }
  }

  function ping(then) {
    if (!st.connected) { if (then) then(); return; }
    const id = st.nextId++;
    const t0 = performance.now();
    st.pending.set(id, (m) => {
      const t1 = performance.now();
      if (m.t !== undefined) {
        st.pings.push({ rtt: (t1 - t0) / 1000, offset: m.t - (t0 + t1) / 2000 });
        if (st.pings.length > 20) st.pings.shift();
        const b = bestLink();
        $("link").textContent = b ? `round trip ${(b.rtt_s * 1000).toFixed(1)} ms` : "-";
      }
      if (then) then();
    });
    send({ cmd: "ping", id });
  }

  function bestLink() {
    if (!st.pings.length) return null;
    const b = st.pings.reduce((a, p) => (p.rtt < a.rtt ? p : a));
    return { rtt_s: b.rtt, offset_s: b.offset };
  }

  function refused(m) {
    notice(`${m.cmd || "message"}: ${m.error}`, true);
    if (m.cmd === "ball") {
      dropDrag(); // not ours to steer now: stop sending until the next press
      const ball = $("ball");
      ball.classList.add("refused");
      setTimeout(() => ball.classList.remove("refused"), 800);
    }
  }

  function notice(text, bad) {
    const n = $("notice");
    n.textContent = text;
    n.classList.toggle("bad", !!bad);
    clearTimeout(st.noticeTimer);
    st.noticeTimer = setTimeout(() => { n.textContent = ""; }, 5000);
  }

  function setConnection(text, ok) {
    $("connection").textContent = text;
    $("conn-dot").classList.toggle("ok", ok);
  }

  // -- state from the daemon --------------------------------------------------------------------------
  function snapshot(s) {
    st.limits = s.limits;
    st.home = s.home;
    $("limit-pan").textContent = `${fmt(s.limits.pan_deg[0], 0)} … ${fmt(s.limits.pan_deg[1], 0)}`;
    $("limit-tilt").textContent = `${fmt(s.limits.tilt_deg[0], 0)} … ${fmt(s.limits.tilt_deg[1], 0)}`;
    record(s);
  }

  function fmt(v, digits) {
    const s = v.toFixed(digits === undefined ? 2 : digits);
    return /^-0(\.0*)?$/.test(s) ? s.slice(1) : s;
  }

  function record(r) {
    st.rec = r;
    const h = st.history;
    if (r.present && r.target && (!h.length || r.t >= h[h.length - 1].t + 0.1)) { // 10 points a second
      h.push({ t: r.t, tp: r.target.pan_deg, tt: r.target.tilt_deg, pp: r.present.pan_deg, pt: r.present.tilt_deg });
      while (h.length && h[0].t < r.t - PLOT_S) h.shift();
    }
    const vk = `${r.q_target}|${r.q_goal}|${r.q_present}`;
    if (vk !== st.viewKey) { st.viewKey = vk; st.dirty = true; }
    st.plotDirty = st.textDirty = true;
    schedule();
  }

  /** The numbers and the status (at most TEXT_MS apart: every change costs the page a layout). */
  function showText(r) {
    for (const k of ["present", "goal", "target"]) {
      setText(`${k}-pan`, r[k] ? fmt(r[k].pan_deg) : "-");
      setText(`${k}-tilt`, r[k] ? fmt(r[k].tilt_deg) : "-");
    }
    setText("rate", `${r.rate_hz.toFixed(0)} Hz`);
    setText("overruns", String(r.overruns));
    setStatus("input", r.input, r.input !== "ok" ? "bad" : "");
    setStatus("bus", r.bus, r.bus !== "ok" ? "bad" : "");
    const faults = r.faulted.length ? r.faulted.join(", ") : "none";
    setStatus("faults", r.fault_hold ? `${faults} (holding)` : faults, r.faulted.length || r.fault_hold ? "bad" : "");
    setStatus("hold-state", r.hold ? "on: the ball is ignored" : "off", r.hold ? "warn" : "");
    setText("mode", r.mode);
    setText("dragging", r.dragging ? "yes" : "no");
    const hold = $("hold");
    const pressed = r.hold ? "true" : "false";
    if (hold.getAttribute("aria-pressed") !== pressed) hold.setAttribute("aria-pressed", pressed);
    const sel = $("mapping");
    if (document.activeElement !== sel && sel.value !== r.mode) sel.value = r.mode;
    controller(r.controller);
    presets(r.presets);
  }

  /** Text changes only when it changed (the page then does no layout at rest). */
  function setText(id, text) {
    const el = $(id);
    if (el.textContent !== text) el.textContent = text;
    return el;
  }

  function setStatus(id, text, cls) {
    const el = setText(id, text);
    if (el.className !== cls) el.className = cls;
  }

  function controller(holder) {
    const el = $("controller");
    const you = holder != null && holder === st.client;
    setText("controller", holder == null ? "nobody" : you ? `you (${holder})` : holder);
    const cls = holder == null ? "" : you ? "you" : "other";
    if (el.className !== cls) el.className = cls;
    $("lease-take").hidden = holder == null || you;
    $("lease-release").hidden = !you;
    $("lease-request").hidden = you;
  }

  function presets(names) {
    const key = names.join("\u0000");
    if (key === st.presetKey) return;
    st.presetKey = key;
    const box = $("presets");
    for (const b of [...box.querySelectorAll("button.preset")]) b.remove();
    for (const name of names) {
      const b = document.createElement("button");
      b.type = "button";
      b.className = "preset";
      b.textContent = name;
      b.title = `glide to preset ${name}`;
      b.dataset.testid = `preset-${name}`;
      b.addEventListener("click", () => request({ cmd: "preset", name }));
      box.appendChild(b);
    }
  }

  function fillModes(modes) {
    const sel = $("mapping");
    if (sel.options.length === modes.length) return;
    sel.textContent = "";
    for (const m of modes) {
      const o = document.createElement("option");
      o.value = m;
      o.textContent = m;
      sel.appendChild(o);
    }
  }

  // -- controls ---------------------------------------------------------------------------------------
  function wireControls() {
    $("home").addEventListener("click", () => request({ cmd: "home" }));
    $("store-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      const name = $("preset-name").value.trim();
      if (!/^[A-Za-z0-9_-]{1,64}$/.test(name)) { notice("a preset name is letters, digits, - and _", true); return; }
      request({ cmd: "store", name }, (r) => notice(r.ok ? `stored preset ${name}` : r.error, !r.ok));
    });
    $("mapping").addEventListener("change", (ev) => request({ cmd: "mapping", mode: ev.target.value }));
    $("hold").addEventListener("click", () => request({ cmd: "hold", on: !(st.rec && st.rec.hold) }));
    $("lease-request").addEventListener("click", () =>
      request({ cmd: "lease", action: "request" }, (r) => {
        if (!r.ok) notice(`${r.error}: "Take over" takes it`, true);
      }));
    $("lease-take").addEventListener("click", () => request({ cmd: "lease", action: "request", force: true }));
    $("lease-release").addEventListener("click", () => request({ cmd: "lease", action: "release" }));
    $("token-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      st.token = $("token-input").value.trim();
      sessionStorage.setItem("bridge-token", st.token);
      if (!st.ws) connect();
    });
  }

  // -- the virtual ball -------------------------------------------------------------------------------
  function ballPoint(ev) {
    const r = $("ball").getBoundingClientRect();
    return { px: ev.clientX - r.left, py: ev.clientY - r.top, width: r.width, height: r.height };
  }

  function sendBall(phase, p, ev) {
    const msg = p ? { cmd: "ball", phase, px: p.px, py: p.py, width: p.width, height: p.height } : { cmd: "ball", phase };
    if (!send(msg)) return;
    ballLog.push({ ...msg, event: ev ? ev.type : null, t: ev ? ev.timeStamp : performance.now(), sent: performance.now() });
    if (ballLog.length > 2000) ballLog.splice(0, 1000);
  }

  function wireBall() {
    const ball = $("ball");
    ball.addEventListener("pointerdown", (ev) => {
      if (st.drag || !st.connected) return;
      if (ev.pointerType === "mouse" && ev.button !== 0) return;
      ev.preventDefault();
      ball.focus({ preventScroll: true });
      ball.setPointerCapture(ev.pointerId);
      const p = ballPoint(ev);
      st.drag = { pointerId: ev.pointerId, last: p, start: p, lastSent: performance.now(), lastEvent: null, timer: null };
      ball.classList.add("dragging");
      sendBall("down", p, ev);
      st.keepaliveTimer = setInterval(keepalive, st.keepaliveMs);
      st.ballDirty = true;
      schedule();
    });
    // pointerrawupdate (secure contexts: localhost, https) comes as the input arrives; pointermove waits
    // for the next frame. Moves closer together than MOVE_MS are merged into the newest one.
    ball.addEventListener(RAW ? "pointerrawupdate" : "pointermove", (ev) => {
      const d = st.drag;
      if (!d || ev.pointerId !== d.pointerId) return;
      d.last = ballPoint(ev);
      d.lastEvent = ev;
      st.ballDirty = true;
      schedule();
      const wait = d.lastSent + MOVE_MS - performance.now();
      if (wait <= 0) sendMove(d);
      else if (!d.timer) d.timer = setTimeout(() => { d.timer = null; if (st.drag === d) sendMove(d); }, wait);
    });
    const end = (ev) => {
      const d = st.drag;
      if (!d || (ev && ev.pointerId !== undefined && ev.pointerId !== d.pointerId)) return;
      if (d.timer) sendMove(d); // the newest position first
      sendBall("up", null, ev);
      dropDrag();
    };
    ball.addEventListener("pointerup", end);
    ball.addEventListener("pointercancel", end);
    ball.addEventListener("lostpointercapture", end);
    // Hidden or unfocused: stop sending (the daemon ends the drag after its idle time), but send no
    // "up": a page that is closing must leave its drag open, so that the server sees the input lost.
    window.addEventListener("blur", () => dropDrag());
    document.addEventListener("visibilitychange", () => { if (document.hidden) dropDrag(); });
    ball.addEventListener("keydown", (ev) => {
      if (ev.key === "Home") { ev.preventDefault(); request({ cmd: "home" }); return; }
      const dir = { ArrowRight: [1, 0], ArrowLeft: [-1, 0], ArrowUp: [0, 1], ArrowDown: [0, -1] }[ev.key];
      if (!dir || st.drag || !st.connected) return;
      ev.preventDefault();
      const r = ball.getBoundingClientRect();
      const s = Math.min(r.width, r.height) / 2;
      const k = NUDGE * (ev.shiftKey ? 5 : 1) * s;
      const c = { px: r.width / 2, py: r.height / 2, width: r.width, height: r.height };
      sendBall("down", c, ev);
      sendBall("move", { ...c, px: c.px + dir[0] * k, py: c.py - dir[1] * k }, ev);
      sendBall("up", null, ev);
    });
  }

  function sendMove(d) {
    d.lastSent = performance.now();
    sendBall("move", d.last, d.lastEvent);
    d.lastEvent = null;
  }

  /** A held pointer that does not move still steers: resend its position before the drag's idle end. */
  function keepalive() {
    const d = st.drag;
    if (!d) return;
    if (performance.now() - d.lastSent >= st.keepaliveMs * 0.8) {
      d.lastSent = performance.now();
      sendBall("move", d.last, null);
    }
  }

  function dropDrag() {
    if (st.drag && st.drag.timer) clearTimeout(st.drag.timer);
    st.drag = null;
    clearInterval(st.keepaliveTimer);
    st.keepaliveTimer = null;
    $("ball").classList.remove("dragging");
    st.ballDirty = true;
    schedule();
  }

  // -- drawing ----------------------------------------------------------------------------------------
  /** The canvas sized to its box (device pixels); its 2D context scaled to CSS pixels, cleared. */
  function fit(canvas) {
    const r = canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(r.width * dpr));
    const h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx, w: r.width, h: r.height, key: `${w}x${h}@${dpr}` };
  }

  /** What does not move (grids, limits, shading) is drawn once per size and limits, then copied. */
  const layers = new Map();
  function background(id, f, key, draw) {
    const k = `${f.key}|${key}`;
    let layer = layers.get(id);
    if (!layer || layer.key !== k) {
      const c = document.createElement("canvas");
      const dpr = window.devicePixelRatio || 1;
      c.width = Math.round(f.w * dpr);
      c.height = Math.round(f.h * dpr);
      const ctx = c.getContext("2d");
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      draw(ctx);
      layer = { key: k, canvas: c };
      layers.set(id, layer);
    }
    f.ctx.save();
    f.ctx.setTransform(1, 0, 0, 1, 0, 0);
    f.ctx.drawImage(layer.canvas, 0, 0);
    f.ctx.restore();
  }
  const limitsKey = () => (st.limits ? JSON.stringify(st.limits) : "");

  function qrot(q, v) { // rotate v by the unit quaternion q = [w, x, y, z]
    const [w, x, y, z] = q;
    const tx = 2 * (y * v[2] - z * v[1]);
    const ty = 2 * (z * v[0] - x * v[2]);
    const tz = 2 * (x * v[1] - y * v[0]);
    return [v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx)];
  }
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]); return [a[0] / n, a[1] / n, a[2] / n]; };
  const dir = (pan, tilt) => [Math.cos(tilt) * Math.cos(pan), Math.cos(tilt) * Math.sin(pan), Math.sin(tilt)];

  // The sphere is seen from behind the camera's home direction, a little to its right and above.
  const VIEW = (() => {
    const a = 205 * DEG, e = 22 * DEG;
    const v = [Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)];
    const r = norm(cross([0, 0, 1], v));
    return { r, u: cross(v, r), v };
  })();

  function drawSphere() {
    const f = fit($("sphere"));
    const { ctx, w, h } = f;
    const R = Math.min(w, h) * 0.4, cx = w / 2, cy = h / 2;
    const P = (p) => [cx + R * dot(p, VIEW.r), cy - R * dot(p, VIEW.u), dot(p, VIEW.v)];
    background("sphere", f, limitsKey(), (bg) => sphereBackground(bg, P, R, cx, cy));
    const r = st.rec;
    if (!r) return;
    for (const [key, color, width] of [["q_target", C.target, 2], ["q_goal", C.goal, 2], ["q_present", C.present, 3]]) {
      const q = r[key];
      if (!q) continue;
      const t = P(qrot(q, [1, 0, 0]));
      ctx.strokeStyle = color; ctx.lineWidth = width;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(t[0], t[1]); ctx.stroke();
      ctx.fillStyle = color;
      ctx.beginPath(); ctx.arc(t[0], t[1], t[2] >= 0 ? 5 : 3.5, 0, 2 * Math.PI); ctx.fill();
      if (key === "q_present") drawCamera(ctx, P, q, color);
    }
  }

  function sphereBackground(ctx, P, R, cx, cy) {
    const g = ctx.createRadialGradient(cx - R * 0.3, cy - R * 0.3, R * 0.1, cx, cy, R);
    g.addColorStop(0, "#ffffff");
    g.addColorStop(1, "#e5e9f0");
    ctx.fillStyle = g;
    ctx.beginPath(); ctx.arc(cx, cy, R, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#b8c0cc"; ctx.lineWidth = 1; ctx.stroke();
    // a curve on the sphere: the near half solid, the far half faint
    const curve = (pts, front, back) => {
      for (const [near, color] of [[false, back], [true, front]]) {
        ctx.strokeStyle = color;
        ctx.beginPath();
        for (let i = 1; i < pts.length; i++) {
          const a = P(pts[i - 1]), b = P(pts[i]);
          if ((a[2] + b[2] >= 0) === near) { ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); }
        }
        ctx.stroke();
      }
    };
    ctx.lineWidth = 1;
    for (let lat = -60; lat <= 60; lat += 30) {
      const pts = [];
      for (let i = 0; i <= 72; i++) pts.push(dir(i * 5 * DEG, lat * DEG));
      curve(pts, lat === 0 ? "#9aa5b1" : C.grid, "rgba(216,221,227,0.35)");
    }
    for (let lon = 0; lon < 360; lon += 30) {
      const pts = [];
      for (let i = -18; i <= 18; i++) pts.push(dir(lon * DEG, i * 5 * DEG));
      curve(pts, C.grid, "rgba(216,221,227,0.35)");
    }
    // the reachable set: pan and tilt within the joint limits
    if (st.limits) {
      const [p0, p1] = st.limits.pan_deg.map((d) => d * DEG);
      const [t0, t1] = st.limits.tilt_deg.map((d) => d * DEG);
      const span = Math.min(p1 - p0, 2 * Math.PI);
      const n = 90;
      const pts = [];
      for (let i = 0; i <= n; i++) pts.push(dir(p0 + (span * i) / n, t0));
      if (p1 - p0 < 2 * Math.PI) for (let i = 0; i <= 20; i++) pts.push(dir(p0 + span, t0 + ((t1 - t0) * i) / 20));
      for (let i = n; i >= 0; i--) pts.push(dir(p0 + (span * i) / n, t1));
      if (p1 - p0 < 2 * Math.PI) for (let i = 20; i >= 0; i--) pts.push(dir(p0, t0 + ((t1 - t0) * i) / 20));
      ctx.setLineDash([4, 3]); ctx.lineWidth = 1.5;
      curve(pts, "#4ade80", "rgba(74,222,128,0.3)");
      ctx.setLineDash([]);
    }
    // world axes
    ctx.font = "12px system-ui, sans-serif";
    for (const [v, label] of [[[1, 0, 0], "x"], [[0, 1, 0], "y (left)"], [[0, 0, 1], "z (up)"]]) {
      const t = P(v.map((c) => c * 1.12));
      ctx.strokeStyle = C.muted; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(t[0], t[1]); ctx.stroke();
      ctx.fillStyle = C.muted;
      ctx.fillText(label, t[0] + 4, t[1] - 2);
    }
  }

  function drawCamera(ctx, P, q, color) {
    const f = qrot(q, [1, 0, 0]), l = qrot(q, [0, 1, 0]), u = qrot(q, [0, 0, 1]);
    const at = (a, b) => P([0, 1, 2].map((i) => f[i] * 0.78 + l[i] * a * 0.16 + u[i] * b * 0.11));
    const corners = [at(1, 1), at(-1, 1), at(-1, -1), at(1, -1)];
    const o = P([0, 0, 0]);
    ctx.strokeStyle = color; ctx.lineWidth = 1.2;
    ctx.beginPath();
    corners.forEach((c, i) => (i ? ctx.lineTo(c[0], c[1]) : ctx.moveTo(c[0], c[1])));
    ctx.closePath();
    for (const c of corners) { ctx.moveTo(o[0], o[1]); ctx.lineTo(c[0], c[1]); }
    ctx.stroke();
    const top = P([0, 1, 2].map((i) => f[i] * 0.78 + u[i] * 0.2)); // the camera's up
    const mid = P([0, 1, 2].map((i) => f[i] * 0.78 + u[i] * 0.11));
    ctx.beginPath(); ctx.moveTo(mid[0], mid[1]); ctx.lineTo(top[0], top[1]); ctx.stroke();
  }

  function drawGauge(id, sideView) {
    const f = fit($(id));
    const { ctx, w, h } = f;
    const R = Math.min(w, h) * 0.34, cx = w / 2, cy = h / 2;
    // pan from above: 0 points up the screen, positive (left) turns counter-clockwise;
    // tilt from the side: 0 points right, positive (up) turns counter-clockwise
    const at = (deg, k) => {
      const a = deg * DEG;
      return sideView ? [cx + R * k * Math.cos(a), cy - R * k * Math.sin(a)] : [cx - R * k * Math.sin(a), cy - R * k * Math.cos(a)];
    };
    background(id, f, limitsKey(), (bg) => gaugeBackground(bg, at, R, cx, cy, sideView));
    const r = st.rec;
    if (!r) return;
    const axis = sideView ? "tilt_deg" : "pan_deg";
    ctx.lineCap = "round";
    for (const [key, color, width] of [["target", C.target, 2], ["goal", C.goal, 2], ["present", C.present, 3.5]]) {
      if (!r[key]) continue;
      const p = at(r[key][axis], 0.95);
      ctx.strokeStyle = color; ctx.lineWidth = width;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(p[0], p[1]); ctx.stroke();
    }
    ctx.fillStyle = C.ink;
    ctx.beginPath(); ctx.arc(cx, cy, 3, 0, 2 * Math.PI); ctx.fill();
  }

  function gaugeBackground(ctx, at, R, cx, cy, sideView) {
    ctx.strokeStyle = C.grid; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.arc(cx, cy, R, 0, 2 * Math.PI);
    for (let d = 0; d < 360; d += 30) {
      const a = at(d, 0.9), b = at(d, 1.0);
      ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
    }
    ctx.stroke();
    const lim = st.limits && (sideView ? st.limits.tilt_deg : st.limits.pan_deg);
    if (lim) { // the joint's range
      ctx.strokeStyle = C.limit; ctx.lineWidth = 6; ctx.lineCap = "butt";
      ctx.beginPath();
      const span = Math.min(lim[1] - lim[0], 360);
      for (let i = 0; i <= 60; i++) {
        const p = at(lim[0] + (span * i) / 60, 1.0);
        i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]);
      }
      ctx.stroke();
    }
    ctx.fillStyle = C.muted; ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "center";
    const labels = sideView ? [[0, "0"], [90, "+90"], [-90, "-90"]] : [[0, "0"], [90, "+90"], [-90, "-90"], [180, "180"]];
    for (const [d, t] of labels) { const p = at(d, 1.25); ctx.fillText(t, p[0], p[1] + 4); }
  }

  function drawPlot() {
    const { ctx, w, h } = fit($("plot"));
    const hist = st.history;
    const left = 44, right = 10, top = 20, bottom = 22;
    const pw = w - left - right, ph = h - top - bottom;
    if (pw <= 0 || ph <= 0) return;
    const tEnd = hist.length ? hist[hist.length - 1].t : 0;
    let lo = Infinity, hi = -Infinity;
    for (const s of hist) for (const v of [s.tp, s.tt, s.pp, s.pt]) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!hist.length) { lo = -10; hi = 10; }
    if (hi - lo < 20) { const m = (hi + lo) / 2; lo = m - 10; hi = m + 10; }
    const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
    const X = (t) => left + pw * (1 - (tEnd - t) / PLOT_S);
    const Y = (v) => top + ph * (1 - (v - lo) / (hi - lo));
    ctx.strokeStyle = C.grid; ctx.lineWidth = 1; ctx.fillStyle = C.muted;
    ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "right";
    const stepDeg = niceStep((hi - lo) / 5);
    for (let v = Math.ceil(lo / stepDeg) * stepDeg; v <= hi; v += stepDeg) {
      ctx.beginPath(); ctx.moveTo(left, Y(v)); ctx.lineTo(left + pw, Y(v)); ctx.stroke();
      ctx.fillText(`${fmt(v, 0)}°`, left - 5, Y(v) + 4);
    }
    ctx.textAlign = "center";
    for (let s = 0; s <= PLOT_S; s += 5) ctx.fillText(s ? `-${s} s` : "now", X(tEnd - s), h - 6);
    const line = (key, color, dash) => {
      ctx.strokeStyle = color; ctx.lineWidth = dash.length ? 1.3 : 2; ctx.setLineDash(dash);
      ctx.beginPath();
      hist.forEach((s, i) => (i ? ctx.lineTo(X(s.t), Y(s[key])) : ctx.moveTo(X(s.t), Y(s[key]))));
      ctx.stroke();
      ctx.setLineDash([]);
    };
    line("tp", C.pan, [5, 4]); line("tt", C.tilt, [5, 4]); line("pp", C.pan, []); line("pt", C.tilt, []);
    ctx.textAlign = "left";
    ctx.fillStyle = C.pan; ctx.fillText("pan", left + 6, 13);
    ctx.fillStyle = C.tilt; ctx.fillText("tilt", left + 40, 13);
  }

  function niceStep(raw) {
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  function drawBall() {
    const f = fit($("ball-canvas"));
    const { ctx, w, h } = f;
    const s = Math.min(w, h) / 2, cx = w / 2, cy = h / 2;
    background("ball", f, "", (bg) => ballBackground(bg, s, cx, cy));
    const d = st.drag;
    if (!d) return;
    const toBall = (p) => { // the same normalization as bridge.rotation.balls.viewport_to_ball
      const sc = Math.min(p.width, p.height) / 2;
      const x = (p.px - p.width / 2) / sc, y = (p.height / 2 - p.py) / sc;
      const n = Math.hypot(x, y);
      return n >= 1 ? [x / n, y / n, 0] : [x, y, Math.sqrt(1 - n * n)];
    };
    const a = toBall(d.start), b = toBall(d.last);
    const om = Math.acos(Math.max(-1, Math.min(1, dot(a, b))));
    ctx.strokeStyle = C.target; ctx.lineWidth = 3; ctx.lineCap = "round";
    ctx.beginPath();
    for (let i = 0; i <= 32; i++) {
      const t = i / 32;
      const k0 = om > 1e-6 ? Math.sin((1 - t) * om) / Math.sin(om) : 1 - t;
      const k1 = om > 1e-6 ? Math.sin(t * om) / Math.sin(om) : t;
      const p = [0, 1].map((j) => a[j] * k0 + b[j] * k1);
      const x = cx + p[0] * s, y = cy - p[1] * s;
      i ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
    }
    ctx.stroke();
    for (const [p, color] of [[a, C.muted], [b, C.target]]) {
      ctx.fillStyle = color;
      ctx.beginPath(); ctx.arc(cx + p[0] * s, cy - p[1] * s, 6, 0, 2 * Math.PI); ctx.fill();
    }
  }

  function ballBackground(ctx, s, cx, cy) {
    const g = ctx.createRadialGradient(cx - s * 0.35, cy - s * 0.4, s * 0.05, cx, cy, s);
    g.addColorStop(0, "#fdfdfd");
    g.addColorStop(0.7, "#cfd8e3");
    g.addColorStop(1, "#9fb0c3");
    ctx.fillStyle = g;
    ctx.beginPath(); ctx.arc(cx, cy, s - 1, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "rgba(31,41,51,0.18)"; ctx.lineWidth = 1;
    ctx.beginPath();
    for (let k = -2; k <= 2; k++) { // a still grid, so that it reads as a ball
      const a = k * 30 * DEG;
      const hw = Math.cos(a) * s;
      ctx.moveTo(cx + hw, cy - Math.sin(a) * s);
      ctx.ellipse(cx, cy - Math.sin(a) * s, hw, hw * 0.12, 0, 0, 2 * Math.PI);
      const mw = Math.abs(Math.sin(a)) * s;
      ctx.moveTo(cx + mw, cy);
      ctx.ellipse(cx, cy, mw, s, 0, 0, 2 * Math.PI);
    }
    ctx.stroke();
  }

  // Frames only when something changed; the plot and the text at most every PLOT_MS / TEXT_MS.
  let queued = false, lastPlot = -Infinity, lastText = -Infinity, later = null;
  function schedule() {
    if (!queued) { queued = true; requestAnimationFrame(frame); }
  }
  function frame(now) {
    queued = false;
    if (st.ballDirty) { st.ballDirty = false; drawBall(); }
    if (st.dirty) {
      st.dirty = false;
      drawSphere();
      drawGauge("pan-gauge", false);
      drawGauge("tilt-gauge", true);
    }
    let wait = Infinity;
    if (st.textDirty && st.rec) {
      if (now - lastText >= TEXT_MS) { st.textDirty = false; lastText = now; showText(st.rec); }
      else wait = Math.min(wait, lastText + TEXT_MS - now);
    }
    if (st.plotDirty) {
      if (now - lastPlot >= PLOT_MS) { st.plotDirty = false; lastPlot = now; drawPlot(); }
      else wait = Math.min(wait, lastPlot + PLOT_MS - now);
    }
    if (wait < Infinity && later === null) later = setTimeout(() => { later = null; schedule(); }, wait);
  }

  function start() {
    st.token = readToken();
    wireControls();
    wireBall();
    controller(null);
    window.addEventListener("resize", () => { st.dirty = st.ballDirty = st.plotDirty = true; schedule(); });
    setInterval(() => ping(), PING_EVERY_MS);
    schedule();
    connect();
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
