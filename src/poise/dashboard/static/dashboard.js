// poise dashboard page: live plots (uPlot) of the rig's telemetry over a websocket, and its
// commands. The page never arms by itself: "arm" is sent only from the confirmation dialog.
"use strict";
(function () {
  const WINDOW_S = 10;                       // seconds of history on the plots
  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  if (token) history.replaceState(null, "", location.pathname);   // keep it off the screen

  const $ = (id) => document.getElementById(id);
  const state = { frames: 0, rows: 0, status: null, rate: 0, connected: false };
  window.poiseDashboard = state;             // read by the browser tests

  // ------------------------------------------------------------------ data and plots
  const COLS = ["t", "theta_deg", "theta_hat_deg", "theta_acc_deg", "rate_deg_s",
    "rate_hat_deg_s", "wheel_rad_s", "wheel_meas_rad_s", "u_V", "late_ms", "rtt_ms"];
  const data = Object.fromEntries(COLS.map((c) => [c, []]));
  const PLOTS = [
    ["p-tilt", "tilt [°]", [["theta_deg", "twin (truth)", "#1d2330", 2],
      ["theta_hat_deg", "device estimate", "#d62728", 1.5],
      ["theta_acc_deg", "accelerometer angle", "#9aa5b1", 1]]],
    ["p-rate", "rate [°/s]", [["rate_deg_s", "twin", "#1d2330", 1.5],
      ["rate_hat_deg_s", "estimate", "#d62728", 1]]],
    ["p-wheel", "wheel speed [rad/s]", [["wheel_rad_s", "twin", "#1f77b4", 1.5],
      ["wheel_meas_rad_s", "encoder", "#9ecae1", 1]]],
    ["p-volt", "motor voltage [V]", [["u_V", "applied", "#2ca02c", 1.5]]],
    ["p-timing", "loop timing [ms]", [["late_ms", "tick lateness", "#ff7f0e", 1],
      ["rtt_ms", "request round trip", "#9467bd", 1]]],
  ];
  const charts = [];
  function plotWidth(el) { return Math.max(240, el.clientWidth - 10); }
  for (const [id, title, series] of PLOTS) {
    const el = $(id);
    const opts = {
      title, width: plotWidth(el), height: id === "p-tilt" ? 240 : 180,
      scales: { x: { time: false } },
      axes: [{ label: "t [s]", size: 34 }, { size: 50 }],
      legend: { live: false },
      cursor: { show: false },
      series: [{ label: "t" }, ...series.map(([, label, stroke, width]) =>
        ({ label, stroke, width, spanGaps: false, points: { show: false } }))],
    };
    const chart = new uPlot(opts, [[], ...series.map(() => [])], el);
    charts.push({ el, chart, cols: series.map((s) => s[0]) });
  }
  // histogram of the loop's tick lateness and of the request round trip (log-spaced bins)
  const histEl = $("p-hist");
  const hist = new uPlot({
    title: "latency histogram (whole run)", width: plotWidth(histEl), height: 180,
    scales: { x: { time: false, distr: 3 }, y: { distr: 3 } },
    axes: [{ label: "ms (bin's lower edge)", size: 34 }, { size: 50, label: "ticks" }],
    legend: { live: false }, cursor: { show: false },
    series: [{ label: "ms" },
      { label: "tick lateness", stroke: "#ff7f0e", fill: "rgba(255,127,14,.35)", paths: uPlot.paths.bars({ size: [0.9, 12] }), points: { show: false } },
      { label: "round trip", stroke: "#9467bd", fill: "rgba(148,103,189,.35)", paths: uPlot.paths.bars({ size: [0.9, 12] }), points: { show: false } }],
  }, [[], [], []], histEl);
  charts.push({ el: histEl, chart: hist, cols: null });
  function showHistogram(s) {
    const a = new Map(), b = new Map();
    for (const [e, c] of (s.lateness || {}).bins || []) a.set(e, c);
    for (const [e, c] of (s.rtt || {}).bins || []) b.set(e, c);
    const xs = [...new Set([...a.keys(), ...b.keys()])].sort((p, q) => p - q);
    if (!xs.length) return;
    hist.setData([xs.map((e) => Math.max(1e3 * e, 1e-3)), xs.map((e) => a.get(e) ?? null),
      xs.map((e) => b.get(e) ?? null)]);
  }
  let dirty = false;
  function redraw() {
    dirty = false;
    const t = data.t;
    if (!t.length) return;
    const t1 = t[t.length - 1];
    for (const { chart, cols } of charts) {
      if (!cols) continue;
      chart.batch(() => {
        chart.setData([t, ...cols.map((c) => data[c])], false);
        chart.setScale("x", { min: Math.max(t[0], t1 - WINDOW_S), max: Math.max(t1, WINDOW_S / 10) });
      });
    }
  }
  function schedule() { if (!dirty) { dirty = true; requestAnimationFrame(redraw); } }
  window.addEventListener("resize", () => {
    for (const { el, chart } of charts) chart.setSize({ width: plotWidth(el), height: chart.height });
  });

  function addRows(rows) {
    const n = rows.t ? rows.t.length : 0;
    if (!n) return;
    if (data.t.length && rows.t[0] < data.t[data.t.length - 1]) {   // a new run: start over
      for (const c of COLS) data[c].length = 0;
    }
    for (const c of COLS) { const src = rows[c] || []; for (let i = 0; i < n; i++) data[c].push(src[i]); }
    const tmin = data.t[data.t.length - 1] - WINDOW_S;
    let cut = 0;
    while (cut < data.t.length && data.t[cut] < tmin) cut++;
    if (cut) for (const c of COLS) data[c].splice(0, cut);
    state.rows += n;
    schedule();
  }

  // ------------------------------------------------------------------ status
  const fmt = (v, d = 2) => (v === null || v === undefined ? "–" : Number(v).toFixed(d));
  const ms = (s) => (s === null || s === undefined ? "–" : (1e3 * s).toFixed(2));
  function showStatus(s) {
    state.status = s;
    $("device").textContent = s.device;
    const a = $("armed");
    a.className = "pill " + (s.armed === true ? "armed" : s.armed === false ? "disarmed" : "unknown");
    a.textContent = s.armed === true ? "ARMED" : s.armed === false ? "disarmed" : "STATE UNKNOWN";
    $("held").textContent = s.held ? "body held" : "";
    $("simt").textContent = fmt(s.t, 1);
    const lat = s.lateness || {};
    showHistogram(s);
    $("latep99").textContent = ms(lat.p99_s);
    for (const b of document.querySelectorAll(".needs-disarmed")) b.disabled = s.armed !== false;
    $("arm").disabled = s.armed === true;
    $("mode").value = s.mode;
    if (s.params && !paramsShown) fillParams(s.params);
    if (s.K && !gainsShown) fillGains(s);
    $("gains").textContent = "[" + (s.K || []).map((k) => fmt(k, 3)).join(", ") + "]";
    $("umax").textContent = fmt(s.u_max, 1);
    $("rec-state").textContent = s.recording ? "recording to " + s.recording : "not recording";
    $("rec-start").disabled = !!s.recording;
    $("rec-stop").disabled = !s.recording;
    const rtt = s.rtt || {};
    const rows = [
      ["tick lateness p50 / p90 / p99 [ms]", `${ms(lat.p50_s)} / ${ms(lat.p90_s)} / ${ms(lat.p99_s)}`],
      ["lateness max [ms] (period " + ms(s.sensor_dt) + ")", ms(lat.max_s)],
      ["tick jitter (σ of the period) [ms]", ms(s.jitter_s)],
      ["late ticks (> 1 period) / resyncs", `${s.overruns} / ${s.resyncs}`],
      ["request round trip p50 / p99 [ms]", `${ms(rtt.p50_s)} / ${ms(rtt.p99_s)}`],
      ["link errors (rig)", s.link_errors],
      ["page update rate [msg/s]", fmt(state.rate, 1)],
      ["clients", s.clients],
    ];
    for (const [k, v] of Object.entries(s.link || {})) rows.push(["frames " + k.replace(/_/g, " "), v]);
    $("stats").innerHTML = "";
    for (const [k, v] of rows) {
      const tr = $("stats").insertRow();
      tr.insertCell().textContent = k;
      tr.insertCell().textContent = v;
    }
    const ev = $("events");
    ev.innerHTML = "";
    for (const [t, text] of (s.events || []).slice(-12).reverse()) {
      const li = document.createElement("li");
      li.textContent = `${fmt(t, 1)} s  ${text}`;
      ev.appendChild(li);
    }
  }
  let gainsShown = false;
  function fillGains(s) {
    const form = $("gains-form");
    const v = { k_theta: s.K[0], k_rate: s.K[1], k_wheel: s.K[2], u_max: s.u_max };
    for (const [k, x] of Object.entries(v)) form.elements[k].value = Number(x).toPrecision(5);
    gainsShown = true;
  }
  let paramsShown = false;
  function fillParams(p) {
    const form = $("params");
    for (const [k, v] of Object.entries(p)) if (form.elements[k]) form.elements[k].value = Number(v).toPrecision(5);
    paramsShown = true;
  }
  function message(text, error) { const m = $("message"); m.textContent = text; m.className = "hint" + (error ? " error" : ""); }

  // ------------------------------------------------------------------ socket and commands
  let ws = null, nextId = 1;
  const waiting = new Map();
  function send(cmd, args = {}) {
    return new Promise((resolve) => {
      if (!ws || ws.readyState !== WebSocket.OPEN) { message("not connected", true); resolve(null); return; }
      const id = nextId++;
      waiting.set(id, resolve);
      ws.send(JSON.stringify({ id, cmd, args }));
    });
  }
  async function run(cmd, args) {
    const r = await send(cmd, args);
    if (r) message(r.ok ? `${cmd}: done` : `${cmd}: ${r.error}`, !r.ok);
    return r;
  }
  let count = 0, t0 = performance.now();
  setInterval(() => {
    const now = performance.now();
    state.rate = (1e3 * count) / (now - t0);
    count = 0; t0 = now;
    $("fps").textContent = state.rate.toFixed(1);
  }, 1000);
  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${proto}//${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : ""));
    ws.onopen = () => { state.connected = true; $("conn").className = "pill on"; $("conn").textContent = "live"; };
    ws.onclose = () => {
      state.connected = false;
      $("conn").className = "pill off"; $("conn").textContent = "disconnected";
      for (const r of waiting.values()) r(null);
      waiting.clear();
      setTimeout(connect, 1000);
    };
    ws.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      if (msg.type === "data") {
        state.frames++; count++;
        $("frames").textContent = state.frames;
        addRows(msg.rows);
        if (msg.status) showStatus(msg.status);
      } else if (msg.type === "reply") {
        const r = waiting.get(msg.id);
        waiting.delete(msg.id);
        if (r) r(msg);
      }
    };
  }
  connect();

  // ------------------------------------------------------------------ buttons
  const dialog = $("arm-dialog");
  $("disarm").onclick = () => run("disarm");
  $("arm").onclick = () => { dialog.returnValue = ""; dialog.showModal(); };
  dialog.addEventListener("close", () => {
    if (dialog.returnValue === "arm") run("arm", { confirm: true });
    else message("arm cancelled");
  });
  document.addEventListener("keydown", (e) => {
    if (e.key === "Escape" && !dialog.open) run("disarm");
  });
  $("place").onclick = () => run("place", { tilt_deg: Number($("tilt").value) });
  $("release").onclick = () => run("release");
  $("tap").onclick = () => run("tap", { impulse_mNms: Number($("tap-size").value) });
  $("reset-device").onclick = () => run("reset_device");
  $("set-mode").onclick = () => run("set_mode", { mode: $("mode").value });
  $("params").onsubmit = async (e) => {
    e.preventDefault();
    const args = {};
    for (const el of e.target.elements) if (el.name && el.value.trim() !== "") args[el.name] = Number(el.value);
    const r = await run("set_params", args);
    if (r && r.ok) { paramsShown = false; }
  };
  $("gains-form").onsubmit = async (e) => {
    e.preventDefault();
    const args = {};
    for (const el of e.target.elements) if (el.name && el.value.trim() !== "") args[el.name] = Number(el.value);
    const r = await run("set_gains", args);
    if (r && r.ok) { gainsShown = false; }
  };
  $("reload-gains").onclick = () => { gainsShown = false; if (state.status) fillGains(state.status); };
  $("reload-params").onclick = () => { paramsShown = false; if (state.status) fillParams(state.status.params); };
  const stamp = new Date().toISOString().slice(0, 19).replace(/[-:]/g, "").replace("T", "-");
  $("rec-name").value = `run-${stamp}.poiserun`;
  $("rec-start").onclick = () => run("record_start", { name: $("rec-name").value });
  $("rec-stop").onclick = () => run("record_stop");
})();
