"use strict";
// bmh workbench page: sliders -> POST /api/run (debounced, latest wins) -> curves, criteria, outline.
(function () {
  const $ = (id) => document.getElementById(id);
  const client = Math.random().toString(36).slice(2, 12);
  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  const headers = { "Content-Type": "application/json" };
  if (token) headers["X-Bmh-Token"] = token;
  const DEBOUNCE_MS = 2;
  // the sliders whose parameter the environment has (set in init: a rigid seat has no recliner)
  let sliders = Array.from(document.querySelectorAll("input[type=range]"));
  let seq = 0, drawnSeq = -1, timer = null, pulse = "env", model = null;
  let live = null, pinned = null, charts = [], frame = 0;
  // state a test or the latency benchmark reads; setSlider moves a slider as a user's drag does
  // onDrawn (when set): called after each drawn answer or shown error (the latency benchmark
  // waits on it instead of polling the page, which would take CPU from the server's run)
  window.bmhWorkbench = { onDrawn: null, drawn: 0, lastSeq: -1, drawnSeq: -1, drawnAt: 0, serverMs: [],
    setSlider(id, value) { const s = $(id); s.value = value; s.dispatchEvent(new Event("input")); return performance.now(); } };

  function overrides() {
    const o = {};
    for (const s of sliders) o[s.dataset.path] = Number(s.value);
    return o;
  }
  function showOutputs() { for (const s of sliders) $(s.id + "_out").textContent = s.value; }
  function setError(msg) {
    $("error").textContent = msg || "";
    if (msg && window.bmhWorkbench.onDrawn) window.bmhWorkbench.onDrawn();
  }

  async function post(url, body) {
    const r = await fetch(url, { method: "POST", headers, body: JSON.stringify(body) });
    const j = await r.json();
    if (!r.ok) throw new Error(j.error || (j.detail ? JSON.stringify(j.detail) : r.statusText));
    return j;
  }

  // at most one request of this page in flight: a move while one runs only marks the newest
  // values as wanted (sent when the answer comes), so quick moves never queue up; an idle page
  // sends at once (a short debounce only merges the events of one drag step)
  let inFlight = false, pending = false;
  function schedule() {
    showOutputs();
    if (inFlight) { pending = true; return; }
    if (timer) clearTimeout(timer);
    timer = setTimeout(run, DEBOUNCE_MS);
  }

  async function run() {
    timer = null;
    inFlight = true;
    pending = false;
    try { await runOnce(); } finally {
      inFlight = false;
      if (pending) schedule();
    }
  }

  async function runOnce() {
    const my = ++seq;
    window.bmhWorkbench.lastSeq = my;
    $("status").textContent = "running #" + my;
    try {
      const res = await post("api/run", { overrides: overrides(), pulse, model, seq: my, client });
      if (res.superseded || res.seq < drawnSeq || res.seq !== seq) return;  // a newer one is coming
      drawnSeq = res.seq;
      setError("");
      live = res;
      window.bmhWorkbench.live = res;
      draw();
      window.bmhWorkbench.serverMs.push(res.timing_ms.server);
      $("status").textContent = "#" + res.seq + " server " + res.timing_ms.server.toFixed(0) + " ms";
    } catch (e) {
      if (my === seq) { setError(String(e.message || e)); $("status").textContent = "error (last good result kept)"; }
    }
  }

  function fmt(v) { return v === null || v === undefined ? "-" : (Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3)); }

  function drawTable() {
    const tb = $("criteria").querySelector("tbody");
    tb.textContent = "";
    const ref = {};
    if (pinned) for (const r of pinned.criteria) ref[r.name] = r;
    for (const r of live.criteria) {
      const tr = document.createElement("tr");
      tr.dataset.name = r.name;
      const p = ref[r.name];
      const cells = [r.name + (r.unit && r.unit !== "1" ? " [" + r.unit + "]" : ""), fmt(r.value),
        p ? fmt(p.value) : "", p && r.value !== null && p.value !== null ? fmt(r.value - p.value) : "",
        r.limits || ""];
      cells.forEach((c, i) => {
        const td = document.createElement("td");
        td.textContent = c;
        if (i === 1) { td.className = "live" + (r.colour ? " c-" + r.colour : ""); }
        if (i === 2) { td.className = "pinned" + (p && p.colour ? " c-" + p.colour : ""); }
        if (i === 4) { td.className = "limits"; }
        tr.appendChild(td);
      });
      tb.appendChild(tr);
    }
    // which limits the table shows: the chosen pulse's protocol, or a guide for a pulse no
    // protocol owns (the environment's own, an uploaded CSV); never unlabelled
    const pr = live.protocol;
    $("limits_of").textContent = "Limits: " + pr.limits_of + (pr.own_pulse ? "" :
      " (a guide: the pulse is not this protocol's own)") +
      (pr.scored ? "" : pr.status.length ? " -- " + pr.status.join("; ") : " -- values against the limits, no points");
    let points;
    if (pr.scored && pr.points !== null) {
      points = "Points: " + fmt(pr.points) + " of " + fmt(pr.max_points) + " (this pulse)" +
        (pinned && pinned.protocol.points !== null ? ", pinned " + fmt(pinned.protocol.points) : "");
    } else {
      const v = live.criteria.filter((r) => r.verdict);
      points = v.length ? "No points (" + pr.name + "): " + v.map((r) => r.name + " " + r.verdict).join(", ") :
        "No points and no verdict (" + pr.name + ")";
    }
    const g = pr.geometry;
    if (g) {
      const pg = pinned && pinned.protocol.geometry;
      points += g.assessed ? "; static front-seat geometry: " + fmt(g.points) + " of " + fmt(g.max_points) +
        " (both front seats taken identical" + (pg && pg.assessed ? ", pinned " + fmt(pg.points) : "") + ")" :
        "; static geometry " + g.reason;
    }
    $("protocol").textContent = points + (live.warnings.length ? " | warnings: " + live.warnings.join("; ") : "");
  }

  // the static geometry of the seated occupant (the run's seating, t = 0), live and pinned
  const SEATING = [["h_point_x_mm", "H-point x [mm]"], ["h_point_z_mm", "H-point z [mm]"],
    ["backset_mm", "backset [mm]"], ["head_restraint_height_mm", "head-restraint height [mm]"],
    ["effective_height_mm", "effective height [mm]"], ["back_angle_deg", "seat-back angle [deg]"],
    ["cushion_angle_deg", "cushion angle [deg]"], ["torso_angle_deg", "torso angle [deg]"]];
  function drawSeating() {
    const st = live.seating || {}, ps = pinned ? pinned.seating || {} : null;
    const tb = $("seating").querySelector("tbody");
    tb.textContent = "";
    const one = (v) => (typeof v === "number" ? v.toFixed(1) : "-");
    for (const [k, label] of SEATING) {
      const tr = document.createElement("tr");
      tr.dataset.name = k;
      [label, one(st[k]), ps ? one(ps[k]) : ""].forEach((c, i) => {
        const td = document.createElement("td");
        td.textContent = c;
        if (i === 1) td.className = "live";
        if (i === 2) td.className = "pinned";
        tr.appendChild(td);
      });
      tb.appendChild(tr);
    }
    $("seating").querySelector("caption").textContent = live.model + " seated, t = 0" +
      (st.head_restraint ? "" : " (no head restraint)");
  }

  function drawCharts() {
    const c = live.curves;
    if (charts.length !== c.series.length) {
      $("charts").textContent = "";
      charts = c.series.map((s) => {
        const div = document.createElement("div");
        div.className = "chart";
        div.dataset.channel = s.channel;
        $("charts").appendChild(div);
        return new uPlot({
          title: s.label + " [" + s.unit + "]", width: 330, height: 170, legend: { show: false },
          scales: { x: { time: false } },
          series: [{}, { stroke: "#c00", width: 1.5 }, { stroke: "#36c", width: 1, dash: [4, 3] }],
          axes: [{ size: 30 }, { size: 45 }],
        }, [c.t_ms, s.y, s.y.map(() => null)], div);
      });
    }
    c.series.forEach((s, i) => {
      let ref = s.y.map(() => null);
      if (pinned) {
        const ps = pinned.curves.series.find((q) => q.channel === s.channel);
        if (ps && ps.y.length === s.y.length) ref = ps.y;
      }
      charts[i].setData([c.t_ms, s.y, ref]);
    });
  }

  function seatPts(a, p, phi) {
    if (p.frame !== "seat_back" || !a.pivot || !phi) return p.pts;
    const c = Math.cos(phi), s = Math.sin(phi), px = a.pivot[0], pz = a.pivot[1];
    return p.pts.map(([x, z]) => [(x - px) * c + (z - pz) * s + px, -(x - px) * s + (z - pz) * c + pz]);
  }

  function drawOutline(ctx, a, k, colour, W, H) {
    const [x0, x1, z0, z1] = a.limits;
    const sc = Math.min(W / (x1 - x0), H / (z1 - z0));
    const X = (x) => (x - x0) * sc, Z = (z) => (z - z0) * sc;  // z down on screen as in SAE
    const phi = a.seat_rot ? a.seat_rot[k] : 0;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1;
    for (const p of a.seats) {
      const pts = seatPts(a, p, phi);
      ctx.beginPath();
      pts.forEach(([x, z], i) => (i ? ctx.lineTo(X(x), Z(z)) : ctx.moveTo(X(x), Z(z))));
      if (p.kind === "polygon") ctx.closePath();
      ctx.stroke();
    }
    ctx.lineWidth = 2.5;
    ctx.beginPath();
    for (const [i, j] of a.edges) {
      ctx.moveTo(X(a.x[k][i]), Z(a.z[k][i]));
      ctx.lineTo(X(a.x[k][j]), Z(a.z[k][j]));
    }
    ctx.stroke();
  }

  function animate() {
    const cv = $("anim"), ctx = cv.getContext("2d");
    // paused while a request is in flight: the page's main thread is then free to take the
    // answer and draw it at once (the outline resumes from where it was)
    if (live && !inFlight) {
      const a = live.animation, n = a.t_ms.length;
      frame = (frame + 1) % (n * 2);
      const k = Math.min(frame, n - 1);
      ctx.clearRect(0, 0, cv.width, cv.height);
      if (pinned) drawOutline(ctx, pinned.animation, Math.min(k, pinned.animation.t_ms.length - 1), "#36c8", cv.width, cv.height);
      drawOutline(ctx, a, k, "#c00", cv.width, cv.height);
      ctx.fillStyle = "#000";
      ctx.fillText(a.t_ms[k].toFixed(0) + " ms", 8, 14);
    }
    setTimeout(() => requestAnimationFrame(animate), 40);
  }

  function draw() {
    drawTable();
    drawSeating();
    drawCharts();
    const n = drawnSeq;
    // counted as on screen at the next animation frame (after the browser painted the update)
    requestAnimationFrame(() => {
      window.bmhWorkbench.drawnSeq = n;
      window.bmhWorkbench.drawnAt = performance.now();
      window.bmhWorkbench.drawn += 1;
      if (window.bmhWorkbench.onDrawn) window.bmhWorkbench.onDrawn();
    });
  }

  async function upload(file) {
    if (file.size > maxUpload) { setError("pulse file '" + file.name + "': " + file.size + " bytes, expected at most " + maxUpload); return; }
    const body = await file.text();
    const h = Object.assign({}, headers, { "Content-Type": "text/csv" });
    try {
      const r = await fetch("api/pulse?name=" + encodeURIComponent(file.name), { method: "POST", headers: h, body });
      const j = await r.json();
      if (!r.ok) throw new Error(j.error || r.statusText);
      const o = document.createElement("option");
      o.value = j.pulse; o.textContent = j.name + " (" + j.delta_v_kmh.toFixed(1) + " km/h)";
      $("pulse").appendChild(o);
      $("pulse").value = j.pulse;
      pulse = j.pulse;
      setError("");
      schedule();
    } catch (e) { setError(String(e.message || e)); }
  }

  let maxUpload = 1000000;
  async function init() {
    const r = await fetch("api/info", { headers });
    const info = await r.json();
    maxUpload = info.max_upload_bytes;
    $("case").textContent = info.model + " in " + info.environment;
    for (const p of info.pulses) {
      const o = document.createElement("option");
      o.value = p; o.textContent = p === "env" ? "environment's own pulse" : p;
      $("pulse").appendChild(o);
    }
    model = info.model;
    for (const m of info.models) {
      const o = document.createElement("option");
      o.value = m; o.textContent = m;
      $("model").appendChild(o);
    }
    $("model").value = model;
    for (const s of sliders) {
      if (s.dataset.path in info.values) { s.value = info.values[s.dataset.path]; continue; }
      s.disabled = true;
      s.closest("label").hidden = true;
    }
    sliders = sliders.filter((s) => !s.disabled);
    $("save").disabled = !info.can_save;
    for (const s of sliders) s.addEventListener("input", schedule);
    $("model").addEventListener("change", () => { model = $("model").value; schedule(); });
    $("pulse").addEventListener("change", () => { pulse = $("pulse").value; schedule(); });
    $("csv").addEventListener("change", (ev) => { if (ev.target.files.length) upload(ev.target.files[0]); });
    $("pin").addEventListener("click", () => { if (live) { pinned = live; $("message").textContent = "pinned #" + live.seq; draw(); } });
    $("unpin").addEventListener("click", () => { pinned = null; $("message").textContent = ""; if (live) draw(); });
    $("save").addEventListener("click", async () => {
      try {
        const j = await post("api/save", { overrides: overrides(), pulse, model, name: $("save_name").value });
        $("message").textContent = "saved " + j.run_dir + (j.environment_file ? " and " + j.environment_file : "");
      } catch (e) { setError(String(e.message || e)); }
    });
    showOutputs();
    run();
    animate();
  }
  init();
})();
