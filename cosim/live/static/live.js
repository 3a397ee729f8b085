// The live page: plots fed by one WebSocket, the run's state, and the change panel.
"use strict";
(function () {
  const TOKEN = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
  const MAX_POINTS = 4000;
  // what the page holds; window.cosimLive is read by the tests
  const live = { meta: null, t: [], cols: {}, draws: 0, messages: 0, state: null,
                 shown: new Set(), custom: [], panels: [], events: [], errors: [], bode: null };
  window.cosimLive = live;
  let ws = null, dirty = false, nextId = 1, drawsThisSecond = 0;

  function note(text, err) {
    const li = document.createElement("li");
    li.textContent = new Date().toLocaleTimeString() + "  " + text;
    if (err) { li.className = "err"; live.errors.push(text); }
    const ul = $("messages");
    ul.insertBefore(li, ul.firstChild);
    while (ul.children.length > 50) ul.removeChild(ul.lastChild);
  }

  function send(msg) {
    if (!ws || ws.readyState !== 1) { note("not connected", true); return null; }
    msg.id = nextId++;
    if (["set", "command", "start", "stop"].includes(msg.type)) msg.token = TOKEN;
    ws.send(JSON.stringify(msg));
    return msg.id;
  }

  function windowS() { return Number($("window").value); }

  function subscribed() {
    const keys = [];
    for (const g of live.meta.groups) if (live.shown.has(g.key)) keys.push(...g.series);
    keys.push(...live.custom.map((n) => "raw:" + n));
    return keys;
  }

  function subscribe() {
    if (!live.meta || !live.meta.ready) return;
    send({ type: "subscribe", columns: subscribed(), window_s: windowS() });
  }

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function buildPlots() {
    const box = $("plots");
    box.textContent = "";
    const toggles = $("group-toggles");
    toggles.textContent = "";
    for (const g of live.meta.groups) {
      const lab = el("label", {});
      const cb = el("input", { type: "checkbox", "data-group": g.key });
      cb.checked = live.shown.has(g.key);
      cb.addEventListener("change", () => {
        if (cb.checked) live.shown.add(g.key); else live.shown.delete(g.key);
        buildPlots(); subscribe();
      });
      lab.append(cb, " " + g.title);
      toggles.append(lab, " ");
    }
    live.panels = live.meta.groups.filter((g) => live.shown.has(g.key))
      .map((g) => ({ key: g.key, title: g.title, unit: g.unit, series: g.series }));
    if (live.custom.length) live.panels.push({ key: "custom", title: "signals", unit: "",
                                                series: live.custom.map((n) => "raw:" + n) });
    for (const p of live.panels) {
      // title and legend in HTML, drawn once: Plotly's own legend would be redrawn each time
      const head = el("div", { class: "plot-head" });
      head.append(el("b", {}, p.title + (p.unit ? " [" + p.unit + "]" : "")));
      p.series.forEach((k, i) => {
        const s = live.meta.series[k];
        const item = el("span", { class: "key" }, " " + (s ? s.label : k.slice(4)));
        item.prepend(el("i", { style: "background:" + COLORS[i % 6] }));
        head.append(item);
      });
      box.append(head, el("div", { class: "plot", id: "plot-" + p.key }));
    }
    dirty = true;
  }

  function traces(keys) {
    return keys.map((k, i) => {
      const s = live.meta.series[k];
      return { x: live.t, y: live.cols[k] || [], name: s ? s.label : k.slice(4),
               type: "scatter", mode: "lines", line: { width: 1.2, color: COLORS[i % 6] } };
    });
  }

  function draw() {
    if (!dirty || !live.meta || !live.t.length || document.hidden) return;
    dirty = false;
    const t0 = performance.now();
    const tEnd = live.t[live.t.length - 1];
    const range = [Math.max(live.t[0], tEnd - windowS()), tEnd];
    for (const p of live.panels) {
      Plotly.react($("plot-" + p.key), traces(p.series), {
        margin: { l: 55, r: 10, t: 6, b: 24 }, showlegend: false, uirevision: "keep",
        xaxis: { range: range }, yaxis: { title: { text: p.unit, font: { size: 10 } } } },
        { displaylogo: false, responsive: true });
    }
    live.draws++; drawsThisSecond++;
    live.drawMs = performance.now() - t0;
  }

  function onData(m) {
    if (m.reset) { live.t = []; live.cols = {}; }
    live.t = live.t.concat(m.t);
    for (const [k, v] of Object.entries(m.cols)) live.cols[k] = (live.cols[k] || []).concat(v);
    // keep the window, and at most MAX_POINTS (thin the older half)
    const tEnd = live.t[live.t.length - 1];
    let i0 = 0;
    while (i0 < live.t.length && live.t[i0] < tEnd - windowS()) i0++;
    let keep = (a) => a.slice(i0);
    if (live.t.length - i0 > MAX_POINTS) {
      const mid = i0 + Math.floor((live.t.length - i0) / 2);
      keep = (a) => a.slice(i0, mid).filter((_, j) => j % 2 === 0).concat(a.slice(mid));
    }
    live.t = keep(live.t);
    for (const k of Object.keys(live.cols)) live.cols[k] = keep(live.cols[k]);
    live.points = live.t.length;
    live.lastT = tEnd;
    dirty = true;
  }

  function fmt(x, d) { return (x === null || x === undefined) ? "-" : Number(x).toFixed(d); }

  function onState(s) {
    live.state = s;
    $("state-loop").textContent = s.status ? "finished (" + s.status.status + ")" : s.loop;
    $("state-t").textContent = fmt(s.t, 2);
    $("state-rtf").textContent = fmt(s.rtf, s.rtf !== null && s.rtf < 10 ? 3 : 1);
    if (s.bench) {
      $("bench-box").hidden = false;
      $("state-jitter").textContent = fmt(s.bench.jitter_p99_us, 1);
      $("state-jitter-recent").textContent = fmt(s.bench.recent_p99_us, 1);
      $("state-jitter-max").textContent = fmt(s.bench.jitter_max_us, 0);
      $("state-overruns").textContent = s.bench.overruns === undefined ? "-" : s.bench.overruns;
    }
    if (s.safety) { $("safety-box").hidden = false; $("state-safety").textContent = s.safety; }
    const writable = live.meta && live.meta.writable;
    $("btn-start").hidden = !(writable && s.loop === "waiting for start");
    $("btn-stop").hidden = !(writable && (s.loop === "running" || s.loop === "waiting for start"));
    const rd = $("readiness");
    rd.textContent = "";
    for (const [a, r] of Object.entries(s.axes || {})) {
      const d = el("div", { class: "axis-box" });
      d.append(el("h4", {}, a));
      for (const [what, v] of Object.entries(r)) {
        const line = el("div", {}, what + ": ");
        line.append(el("span", { class: v === "ready" || v.startsWith("on") ? "ready-yes"
                                                                             : "ready-no",
                                 "data-ready": a + "." + what }, v));
        d.append(line);
      }
      rd.append(d);
    }
    for (const [a, opts] of Object.entries(s.options || {})) {
      for (const [name, v] of Object.entries(opts)) {
        const inp = document.querySelector(`[data-option="${a}.${name}"]`);
        if (!inp || document.activeElement === inp) continue;
        if (inp.type === "checkbox") inp.checked = !!v; else inp.dataset.current = v;
        const cur = document.querySelector(`[data-current="${a}.${name}"]`);
        if (cur && inp.type !== "checkbox") cur.textContent = "now " + Number(v).toPrecision(4);
      }
    }
    live.events = s.events || [];
    const tb = document.querySelector("#events tbody");
    tb.textContent = "";
    for (const e of live.events) {
      const tr = el("tr", {});
      tr.append(el("td", {}, fmt(e.time_s, 3)), el("td", {}, e.target),
                el("td", {}, String(e.value)));
      tb.append(tr);
    }
  }

  function parseValue(text) {
    try { return JSON.parse(text); } catch (e) { return text; }
  }

  function buildControls() {
    const box = $("controls");
    box.textContent = "";
    if (!live.meta.writable) {
      box.append(el("p", { class: "note" }, "recorded run: read only"));
      return;
    }
    for (const a of live.meta.axes) {
      const d = el("div", { class: "axis-box" });
      d.append(el("h4", {}, a + ": controller options"));
      const cmd = el("div", { class: "opt" });
      const ci = el("input", { type: "text", "data-command": a, value: "0" });
      const cb = el("button", { "data-command-set": a }, "set");
      cb.addEventListener("click", () => send({ type: "command", axis: a,
                                                value: parseValue(ci.value) }));
      cmd.append(el("span", { class: "name" }, "rate command °/s"), ci, cb);
      d.append(cmd);
      for (const o of live.meta.options[a]) {
        const row = el("div", { class: "opt" });
        row.append(el("span", { class: "name" }, o.name));
        const target = a + "." + o.name;
        if (o.kind === "switch") {
          const inp = el("input", { type: "checkbox", "data-option": target });
          inp.checked = o.value;
          inp.addEventListener("change", () => send({ type: "set", target: target,
                                                      value: inp.checked }));
          row.append(inp);
        } else {
          const inp = el("input", { type: "text", "data-option": target, value: o.value });
          const b = el("button", { "data-set": target }, "set");
          const go = () => send({ type: "set", target: target, value: parseValue(inp.value) });
          b.addEventListener("click", go);
          inp.addEventListener("keydown", (ev) => { if (ev.key === "Enter") go(); });
          row.append(inp, b, el("span", { class: "info", "data-current": target }, ""));
        }
        d.append(row);
      }
      box.append(d);
    }
  }

  function onMeta(m) {
    live.meta = m;
    $("title").textContent = m.title || "turret-cosim";
    $("source").textContent = m.source + (m.bench ? " · bench" : "");
    if (!m.ready) return;
    $("btn-stop").textContent = m.bench ? "safe stop" : "stop";
    if (!live.shown.size) for (const g of m.groups) if (g.shown) live.shown.add(g.key);
    const pick = $("raw-pick");
    pick.length = 1;
    for (const n of m.raw) pick.append(el("option", { value: n }, n));
    buildPlots();
    buildControls();
    subscribe();
  }

  function onBode(b) {
    live.bode = b;
    const tr = [], info = [];
    let i = 0;
    for (const [a, r] of Object.entries(b.axes)) {
      if (r.error) { info.push(a + ": " + r.error); continue; }
      const c = COLORS[i++ % 6];
      tr.push({ x: r.f_hz, y: r.mag_db, name: a + " |G|", line: { color: c }, yaxis: "y" });
      tr.push({ x: r.f_hz, y: r.phase_deg, name: a + " arg G", line: { color: c, dash: "dot" },
                yaxis: "y2", xaxis: "x2" });
      info.push(`${a}: model ${r.ready ? "ready" : "not ready"}, loop ${r.stable ? "stable"
        : "UNSTABLE"}, gain margin ${fmt(r.gm_db, 1)} dB, phase margin ${fmt(r.pm_deg, 1)}°`);
    }
    $("bode-info").textContent = `t = ${fmt(b.t, 1)} s — ` + info.join("; ");
    if (!tr.length) return;
    Plotly.react($("bode"), tr, {
      margin: { l: 55, r: 10, t: 10, b: 35 }, grid: { rows: 2, columns: 1, pattern: "independent" },
      xaxis: { type: "log" }, xaxis2: { type: "log", title: { text: "frequency [Hz]" } },
      yaxis: { title: { text: "dB" } }, yaxis2: { title: { text: "deg" } },
      legend: { orientation: "h", font: { size: 10 } } }, { displaylogo: false });
  }

  function connect() {
    const url = `ws://${location.host}/ws?token=${encodeURIComponent(TOKEN)}`;
    ws = new WebSocket(url);
    ws.onopen = () => note("connected");
    ws.onclose = () => {
      $("state-loop").textContent += " (disconnected)";
      note("disconnected from the server", !(live.state && live.state.status));
    };
    ws.onmessage = (ev) => {
      live.messages++;
      const m = JSON.parse(ev.data);
      if (m.type === "data") onData(m);
      else if (m.type === "state") onState(m);
      else if (m.type === "meta") onMeta(m);
      else if (m.type === "bode") onBode(m);
      else if (m.type === "error") note("refused: " + m.error, true);
      else if (m.type === "ack") note(`${m.request} ${m.seq ? "#" + m.seq + " " : ""}queued`);
      else if (m.type === "applied") note(`applied at t = ${fmt(m.time_s, 3)} s: ${m.target}`
                                          + ` = ${m.value}`);
    };
  }

  $("window").addEventListener("change", subscribe);
  $("raw-pick").addEventListener("change", (ev) => {
    const n = ev.target.value;
    if (n && !live.custom.includes(n)) { live.custom.push(n); buildPlots(); subscribe(); }
    ev.target.value = "";
  });
  $("btn-start").addEventListener("click", () => send({ type: "start" }));
  $("btn-stop").addEventListener("click", () => send({ type: "stop" }));
  setInterval(draw, 40);
  setInterval(() => { $("state-fps").textContent = drawsThisSecond; drawsThisSecond = 0; },
              1000);
  if (!TOKEN) note("open the URL printed by cosim, with its token", true);
  else connect();
})();
