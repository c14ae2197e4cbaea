// packhunt's episode viewer: plain JavaScript on two canvases, no library. It reads the episode from the
// <script id="episode-data"> JSON of this page (packhunt.viz.html.episode_data) and loads nothing else.
// window.viewer exposes the state for tests: setStep(t), step(), play(), pause(), playing(), drawnPositions().
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("episode-data").textContent);
  if (D.format !== "packhunt-episode/1") throw new Error("packhunt viewer: unknown data format " + D.format);
  const $ = (id) => document.getElementById(id);
  const T = D.steps, K = D.n_uavs, G = D.n_groups, DT = D.dt;
  const time = D.env_step.map((s) => s * DT), TEND = time[T]; // [s] of each recorded step (a decision may hold several dt)
  const PERIOD = T > 0 ? D.env_step[1] - D.env_step[0] : 1; // env steps of dt per recorded step
  const L = D.field.length, W = D.field.width, RANGE = D.attack_range;
  const SPEEDS = [0.5, 1, 2, 5, 10, 20, 50, 100];
  const TRAIL_S = 10; // seconds of trail behind each UAV
  const TERM_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#a6761d"];

  // ---- the data, decoded once -------------------------------------------------------------------------
  function decode(flat, scale) {
    const n = flat.length / 2, x = new Float64Array(n), y = new Float64Array(n);
    for (let t = 0; t < n; t++) { x[t] = flat[2 * t] / scale; y[t] = flat[2 * t + 1] / scale; }
    return { x: x, y: y };
  }
  const uav = D.uav_pos.map((flat) => decode(flat, D.scale.pos));
  const enemy = decode(D.enemy_pos, D.scale.pos);
  // where each UAV senses the enemy (delayed, noisy, lost messages): only in an episode whose UAVs sense
  const ghost = D.ghost ? D.ghost.pos.map((flat) => decode(flat, D.scale.pos)) : null;
  const pull = decode(D.enemy_field, D.scale.accel);
  const dist = uav.map((u) => u.x.map((x, t) => Math.hypot(x - enemy.x[t], u.y[t] - enemy.y[t])));
  const groupOf = (i) => Math.floor(i / D.uavs_per_group);
  const colorOf = (i) => D.colors.groups[groupOf(i)];
  // groups and UAVs are numbered from 0, as the env's infos and PettingZoo's uav_0 ... (the paper counts from 1)
  const groupLabel = (g) => "group " + g + " (UAVs " + g * D.uavs_per_group + "\u2013" + ((g + 1) * D.uavs_per_group - 1) + ")";
  function termOf(term, i) {
    const col = term.columns[term.of_uav[i]], out = new Float64Array(col.length);
    for (let t = 0; t < col.length; t++) out[t] = term.weight * col[t] / D.scale.reward;
    return out;
  }
  function actionName(i, t) {
    if (t >= T) return "\u2014";
    const a = D.actions[i][t];
    return a === D.backup_action ? "PD (backup)" : D.action_names[a];
  }

  // ---- state ---------------------------------------------------------------------------------------------
  let simTime = 0, step = 0, playing = false, lastTs = null, selected = 0, drawn = null;
  let fieldGeo = null, plotGeo = null, plotLayer = null, terms = null;
  const lastAttack = D.attack_group[T];
  selected = Math.min(K - 1, lastAttack * D.uavs_per_group); // the first UAV of the last attack group

  // ---- helpers -------------------------------------------------------------------------------------------
  function niceStep(span, target) {
    const raw = span / Math.max(1, target), mag = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * mag >= raw) return m * mag;
    return 10 * mag;
  }
  function ticks(lo, hi, target) {
    const s = niceStep(hi - lo, target), out = [];
    for (let v = Math.ceil(lo / s - 1e-9) * s; v <= hi + 1e-9; v += s) out.push(Math.abs(v) < 1e-12 ? 0 : v);
    return out;
  }
  const fmt = (v) => (Math.abs(v) >= 100 || Number.isInteger(v) ? v.toFixed(0) : v.toFixed(Math.abs(v) < 1 ? 2 : 1));
  function setupCanvas(canvas, w, h) {
    const dpr = window.devicePixelRatio || 1;
    canvas.style.width = w + "px"; canvas.style.height = h + "px";
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return ctx;
  }

  // ---- the field -----------------------------------------------------------------------------------------
  function layoutField() {
    const box = $("fieldbox").clientWidth;
    const m = { l: 50, r: 12, t: 8, b: 40 };
    const tall = Math.max(240, 0.66 * window.innerHeight) - m.t - m.b;
    const s = Math.max(1, Math.min((box - m.l - m.r) / L, tall / W));
    const w = m.l + m.r + L * s, h = m.t + m.b + W * s;
    fieldGeo = { m: m, s: s, w: w, h: h, ctx: setupCanvas($("field"), w, h) };
  }
  const px = (x) => fieldGeo.m.l + x * fieldGeo.s;
  const py = (y) => fieldGeo.m.t + (W - y) * fieldGeo.s;

  function drawAxes(ctx) {
    const g = fieldGeo;
    ctx.fillStyle = "#fcfcfc"; ctx.fillRect(px(0), py(W), L * g.s, W * g.s);
    ctx.strokeStyle = "#333"; ctx.lineWidth = 1.2; ctx.strokeRect(px(0), py(W), L * g.s, W * g.s);
    ctx.fillStyle = "#333"; ctx.font = "11px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (const v of ticks(0, L, Math.max(4, L * g.s / 70))) {
      ctx.fillRect(px(v) - 0.5, py(0), 1, 4); ctx.fillText(fmt(v), px(v), py(0) + 6);
    }
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of ticks(0, W, Math.max(3, W * g.s / 50))) {
      ctx.fillRect(px(0) - 4, py(v) - 0.5, 4, 1); ctx.fillText(fmt(v), px(0) - 6, py(v));
    }
    ctx.font = "12px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText("x [m]", px(L / 2), g.h - 2);
    ctx.save(); ctx.translate(12, py(W / 2)); ctx.rotate(-Math.PI / 2); ctx.textBaseline = "middle";
    ctx.fillText("y [m]", 0, 0); ctx.restore();
  }

  function drawZones(ctx, t) {
    if (G <= 1) return;
    const zone = L / G, a = D.attack_group[t];
    ctx.globalAlpha = 0.12; ctx.fillStyle = D.colors.groups[a];
    ctx.fillRect(px(a * zone), py(W), zone * fieldGeo.s, W * fieldGeo.s); ctx.globalAlpha = 1;
    ctx.strokeStyle = "#777"; ctx.setLineDash([6, 4]); ctx.lineWidth = 1;
    for (let g = 1; g < G; g++) { ctx.beginPath(); ctx.moveTo(px(g * zone), py(0)); ctx.lineTo(px(g * zone), py(W)); ctx.stroke(); }
    ctx.setLineDash([]); ctx.font = "12px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (let g = 0; g < G; g++) {
      ctx.fillStyle = g === a ? D.colors.groups[g] : "#666";
      ctx.fillText("zone " + g + (g === a ? " \u00b7 attack" : ""), px((g + 0.5) * zone), py(W) + 4);
    }
    const h = recentHandover(t);
    if (h) {
      ctx.font = "bold 13px sans-serif"; ctx.fillStyle = "#7a5c00";
      ctx.fillText("handover: group " + h.from + " \u2192 group " + h.to, px((h.to + 0.5) * zone), py(W) + 20);
    }
  }
  function recentHandover(t) {
    let found = null;
    for (const h of D.handovers) if (h.step <= t && time[t] < time[h.step] + 5) found = h;
    return found;
  }

  function drawBase(ctx) {
    const bx = px(D.base[0]), by = py(D.base[1]);
    ctx.beginPath(); ctx.arc(bx, by, D.detect_range * fieldGeo.s, 0, 2 * Math.PI);
    ctx.fillStyle = "rgba(150,150,150,0.22)"; ctx.fill();
    ctx.setLineDash([5, 4]); ctx.strokeStyle = "#555"; ctx.lineWidth = 1; ctx.stroke(); ctx.setLineDash([]);
    ctx.beginPath(); ctx.arc(bx, by, 7, 0, 2 * Math.PI); ctx.fillStyle = "#fff"; ctx.fill();
    ctx.lineWidth = 2.2; ctx.strokeStyle = D.colors.base; ctx.stroke();
    ctx.beginPath(); ctx.arc(bx, by, 2.5, 0, 2 * Math.PI); ctx.fillStyle = D.colors.base; ctx.fill();
  }

  function polyline(ctx, xs, ys, from, to) {
    ctx.beginPath(); ctx.moveTo(px(xs[from]), py(ys[from]));
    for (let t = from + 1; t <= to; t++) ctx.lineTo(px(xs[t]), py(ys[t]));
    ctx.stroke();
  }

  function drawTrails(ctx, t) {
    ctx.lineJoin = "round";
    ctx.strokeStyle = D.colors.enemy; ctx.globalAlpha = 0.75; ctx.lineWidth = 1.6;
    if (t > 0) polyline(ctx, enemy.x, enemy.y, 0, t);
    let from = t;
    while (from > 0 && time[from - 1] >= time[t] - TRAIL_S) from--;
    ctx.globalAlpha = 0.45; ctx.lineWidth = 1.2;
    for (let i = 0; i < K && t > from; i++) { ctx.strokeStyle = colorOf(i); polyline(ctx, uav[i].x, uav[i].y, from, t); }
    ctx.globalAlpha = 1;
  }

  function drawRanges(ctx, t) {
    const inside = new Set(D.in_range[t]);
    for (let i = 0; i < K; i++) {
      ctx.beginPath(); ctx.arc(px(uav[i].x[t]), py(uav[i].y[t]), RANGE * fieldGeo.s, 0, 2 * Math.PI);
      ctx.strokeStyle = colorOf(i);
      if (inside.has(i)) { ctx.globalAlpha = 0.95; ctx.lineWidth = 1.6; ctx.setLineDash([]); }
      else { ctx.globalAlpha = 0.35; ctx.lineWidth = 1; ctx.setLineDash([3, 3]); }
      ctx.stroke();
    }
    ctx.globalAlpha = 1; ctx.setLineDash([]);
  }

  function drawPull(ctx, t) {
    const ax = pull.x[t], ay = pull.y[t], a = Math.hypot(ax, ay);
    if (a < 1e-9) return;
    const ux = ax / a, uy = -ay / a, x0 = px(enemy.x[t]) + 9 * ux, y0 = py(enemy.y[t]) + 9 * uy;
    const len = 12 + 34 * Math.min(1, a / Math.max(D.enemy_max_accel, 1e-9));
    const x1 = x0 + len * ux, y1 = y0 + len * uy;
    ctx.strokeStyle = "#8b0000"; ctx.fillStyle = "#8b0000"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(x1 + 3 * ux, y1 + 3 * uy);
    ctx.lineTo(x1 - 6 * ux - 4.5 * uy, y1 - 6 * uy + 4.5 * ux); ctx.lineTo(x1 - 6 * ux + 4.5 * uy, y1 - 6 * uy - 4.5 * ux);
    ctx.closePath(); ctx.fill();
  }

  function drawLabels(ctx, t) {
    ctx.font = "10px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom"; ctx.lineJoin = "round";
    for (let i = 0; i < K; i++) {
      const text = i + " " + actionName(i, t), x = px(uav[i].x[t]) + 8, y = py(uav[i].y[t]) - 6;
      ctx.strokeStyle = "rgba(255,255,255,0.85)"; ctx.lineWidth = 3; ctx.strokeText(text, x, y);
      ctx.fillStyle = colorOf(i); ctx.fillText(text, x, y);
    }
  }

  function drawBodies(ctx, t) {
    const bodies = [], attack = D.attack_group[t];
    for (let i = 0; i < K; i++) {
      const x = px(uav[i].x[t]), y = py(uav[i].y[t]), big = groupOf(i) === attack, side = big ? 13 : 9;
      ctx.fillStyle = colorOf(i); ctx.fillRect(x - side / 2, y - side / 2, side, side);
      ctx.lineWidth = big ? 2.4 : 1; ctx.strokeStyle = "#000"; ctx.strokeRect(x - side / 2, y - side / 2, side, side);
      bodies.push({ i: i, group: groupOf(i), attack: big, x: uav[i].x[t], y: uav[i].y[t], cx: x, cy: y, half: side / 2,
                    color: colorOf(i) });
    }
    const x = px(enemy.x[t]), y = py(enemy.y[t]);
    const ghosts = drawGhosts(ctx, t, x, y);
    ctx.beginPath(); ctx.arc(x, y, 7, 0, 2 * Math.PI); ctx.fillStyle = D.colors.enemy; ctx.fill();
    ctx.lineWidth = 1; ctx.strokeStyle = "#000"; ctx.stroke();
    return { uavs: bodies, ghosts: ghosts,
             enemy: { x: enemy.x[t], y: enemy.y[t], cx: x, cy: y, half: 7, color: D.colors.enemy } };
  }

  // The attack group's ghost markers: a dashed ring in each UAV's colour where it senses the enemy, a thin line
  // from there to the true enemy (ex, ey in px). None without sensing.
  function drawGhosts(ctx, t, ex, ey) {
    const out = [];
    if (!ghost) return out;
    ctx.save(); ctx.lineWidth = 1.6; ctx.setLineDash([3, 2]);
    for (let i = 0; i < K; i++) {
      if (groupOf(i) !== D.attack_group[t]) continue;
      const gx = px(ghost[i].x[t]), gy = py(ghost[i].y[t]);
      ctx.strokeStyle = colorOf(i); ctx.globalAlpha = 0.9;
      ctx.beginPath(); ctx.arc(gx, gy, 6, 0, 2 * Math.PI); ctx.stroke();
      ctx.globalAlpha = 0.4; ctx.beginPath(); ctx.moveTo(gx, gy); ctx.lineTo(ex, ey); ctx.stroke();
      out.push({ i: i, x: ghost[i].x[t], y: ghost[i].y[t], cx: gx, cy: gy, half: 6, color: colorOf(i) });
    }
    ctx.restore();
    return out;
  }

  function drawField(t) {
    const ctx = fieldGeo.ctx;
    ctx.clearRect(0, 0, fieldGeo.w, fieldGeo.h);
    drawAxes(ctx); drawZones(ctx, t); drawBase(ctx); drawTrails(ctx, t); drawRanges(ctx, t); drawPull(ctx, t);
    drawLabels(ctx, t);
    const bodies = drawBodies(ctx, t);
    drawn = { step: t, uavs: bodies.uavs, enemy: bodies.enemy, ghosts: bodies.ghosts,
              base: { x: D.base[0], y: D.base[1], cx: px(D.base[0]), cy: py(D.base[1]) } };
  }

  // ---- the plots below the field ---------------------------------------------------------------------------
  function layoutPlot() {
    const w = Math.max(600, document.body.clientWidth), h = 270;
    const half = w / 2, m = { l: 56, r: 14, t: 24, b: 36 };
    const panel = (x0) => ({ x0: x0 + m.l, x1: x0 + half - m.r, y0: m.t, y1: h - m.b });
    plotGeo = { w: w, h: h, ctx: setupCanvas($("plot"), w, h), dist: panel(0), rew: panel(half) };
    buildPlotLayer();
  }
  const tx = (p, s) => p.x0 + (p.x1 - p.x0) * s / Math.max(TEND, 1e-9); // s: time [s]
  const vy = (p, v) => p.y1 - (p.y1 - p.y0) * (v - p.lo) / Math.max(p.hi - p.lo, 1e-9);

  function panelAxes(ctx, p, title, ylabel) {
    ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.strokeRect(p.x0, p.y0, p.x1 - p.x0, p.y1 - p.y0);
    ctx.font = "11px sans-serif"; ctx.fillStyle = "#333";
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (const v of ticks(0, TEND, 6)) {
      const x = tx(p, v);
      ctx.strokeStyle = "#e6e6e6"; ctx.beginPath(); ctx.moveTo(x, p.y0); ctx.lineTo(x, p.y1); ctx.stroke();
      ctx.fillText(fmt(v), x, p.y1 + 4);
    }
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of ticks(p.lo, p.hi, 5)) {
      const y = vy(p, v);
      ctx.strokeStyle = "#e6e6e6"; ctx.beginPath(); ctx.moveTo(p.x0, y); ctx.lineTo(p.x1, y); ctx.stroke();
      ctx.fillText(fmt(v), p.x0 - 4, y);
    }
    ctx.font = "12px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText("t [s]", (p.x0 + p.x1) / 2, plotGeo.h - 2);
    ctx.textAlign = "left"; ctx.fillText(title, p.x0, p.y0 - 5);
    ctx.save(); ctx.translate(p.x0 - 44, (p.y0 + p.y1) / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = "center";
    ctx.textBaseline = "middle"; ctx.fillText(ylabel, 0, 0); ctx.restore();
    ctx.strokeStyle = "#b38f00"; ctx.setLineDash([4, 3]);
    for (const h of D.handovers) { const x = tx(p, time[h.step]); ctx.beginPath(); ctx.moveTo(x, p.y0); ctx.lineTo(x, p.y1); ctx.stroke(); }
    ctx.setLineDash([]);
  }

  function curve(ctx, p, values) {
    const stride = Math.max(1, Math.floor(values.length / (2 * (p.x1 - p.x0))));
    ctx.beginPath(); ctx.moveTo(tx(p, time[0]), vy(p, values[0]));
    for (let t = stride; t < values.length; t += stride) ctx.lineTo(tx(p, time[t]), vy(p, values[t]));
    ctx.lineTo(tx(p, time[values.length - 1]), vy(p, values[values.length - 1]));
    ctx.stroke();
  }

  function buildPlotLayer() {
    const g = plotGeo, dpr = window.devicePixelRatio || 1;
    plotLayer = document.createElement("canvas"); plotLayer.width = g.w * dpr; plotLayer.height = g.h * dpr;
    const ctx = plotLayer.getContext("2d"); ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, g.w, g.h);
    const dp = g.dist;
    dp.lo = 0; dp.hi = 1.05 * Math.max(RANGE * 2, ...dist.map((d) => d.reduce((a, b) => Math.max(a, b), 0)));
    panelAxes(ctx, dp, "distance of each UAV to the enemy [m]", "distance [m]");
    ctx.strokeStyle = "#555"; ctx.setLineDash([5, 4]); ctx.beginPath();
    ctx.moveTo(dp.x0, vy(dp, RANGE)); ctx.lineTo(dp.x1, vy(dp, RANGE)); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = "#555"; ctx.textAlign = "right"; ctx.textBaseline = "bottom"; ctx.font = "10px sans-serif";
    ctx.fillText("attack range " + fmt(RANGE) + " m", dp.x1 - 3, vy(dp, RANGE) - 1);
    for (let i = 0; i < K; i++) {
      ctx.strokeStyle = colorOf(i); ctx.lineWidth = i === selected ? 2.6 : 1; ctx.globalAlpha = i === selected ? 1 : 0.55;
      curve(ctx, dp, dist[i]);
    }
    ctx.globalAlpha = 1;
    terms = D.reward_terms.map((term, j) => ({ name: term.name, label: term.label, weight: term.weight,
                                                color: TERM_COLORS[j % TERM_COLORS.length], v: termOf(term, selected) }));
    const total = new Float64Array(T + 1);
    for (const term of terms) for (let t = 0; t <= T; t++) total[t] += term.v[t];
    terms.push({ name: "total", label: "total r", weight: null, color: "#000", v: total });
    const rp = g.rew;
    let lo = 0, hi = 0;
    for (const term of terms) for (const v of term.v) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    rp.lo = lo - 0.05 * (hi - lo + 1e-9); rp.hi = hi + 0.30 * (hi - lo + 1e-9); // headroom for the legend
    panelAxes(ctx, rp, "terms of eq. (48), \u03c9 \u00b7 term, UAV " + selected, "reward [1]");
    for (const term of terms) { ctx.strokeStyle = term.color; ctx.lineWidth = term.weight === null ? 2 : 1.3; curve(ctx, rp, term.v); }
  }

  function drawPlot(t) {
    const g = plotGeo, ctx = g.ctx;
    ctx.save(); ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.drawImage(plotLayer, 0, 0); ctx.restore();
    for (const p of [g.dist, g.rew]) {
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1.2; ctx.beginPath();
      ctx.moveTo(tx(p, time[t]), p.y0); ctx.lineTo(tx(p, time[t]), p.y1); ctx.stroke();
    }
    ctx.fillStyle = colorOf(selected); ctx.beginPath(); ctx.arc(tx(g.dist, time[t]), vy(g.dist, dist[selected][t]), 3.5, 0, 7); ctx.fill();
    ctx.font = "11px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    const rp = g.rew, colW = (rp.x1 - rp.x0 - 8) / 3;
    terms.forEach((term, j) => {
      const x = rp.x0 + 6 + (j % 3) * colW, y = rp.y0 + 4 + Math.floor(j / 3) * 14;
      ctx.fillStyle = term.color; ctx.fillRect(x, y + 4, 10, 3);
      const w = term.weight === null ? "" : fmt(term.weight) + "\u00b7";
      ctx.fillText(w + term.label + " " + term.v[t].toFixed(3), x + 13, y);
      ctx.beginPath(); ctx.arc(tx(rp, time[t]), vy(rp, term.v[t]), 2.5, 0, 7); ctx.fill();
    });
  }

  // ---- the side panel, the status line, the clock ----------------------------------------------------------
  const rows = [];
  function buildSide() {
    const legend = [];
    for (let g = 0; g < G; g++) legend.push('<div><span class="sw" style="background:' + D.colors.groups[g] + '"></span>' + groupLabel(g) + "</div>");
    legend.push('<div><span class="sw round" style="background:' + D.colors.enemy + '"></span>enemy, its trail</div>');
    legend.push('<div><span style="color:#8b0000;font-weight:700">\u2192</span> enemy\u2019s pull (eqs. 10\u201311)</div>');
    if (ghost) legend.push('<div><span class="sw round" style="background:#fff;border-style:dashed"></span>where each UAV of the attack group senses the enemy</div>');
    legend.push('<div><span class="sw round" style="background:#fff;border:2px solid #000"></span>base</div>');
    legend.push('<div><span class="sw round" style="background:rgba(150,150,150,.3);border-style:dashed"></span>detection range ' + fmt(D.detect_range) + " m</div>");
    legend.push('<div><span class="sw round" style="background:#fff;border-style:dashed"></span>attack range ' + fmt(RANGE) + " m</div>");
    legend.push('<div><span class="sw" style="border-width:2.5px;width:9px;height:9px"></span>attack group (large)</div>');
    legend.push('<div class="note">groups, zones and UAVs numbered from 0 (the paper\u2019s figures count from 1)</div>');
    $("legend").innerHTML = legend.join("");
    const body = $("uavs").tBodies[0];
    for (let i = 0; i < K; i++) {
      const tr = body.insertRow(), cells = [0, 1, 2, 3].map(() => tr.insertCell());
      cells[0].innerHTML = '<span class="sw" style="background:' + colorOf(i) + '"></span>' + i;
      cells[3].className = "num";
      rows.push({ tr: tr, group: cells[1], action: cells[2], dist: cells[3] });
    }
    const select = $("uav");
    for (let i = 0; i < K; i++) select.add(new Option("UAV " + i + " (group " + groupOf(i) + ")", String(i)));
    select.value = String(selected);
    for (const s of SPEEDS) $("speed").add(new Option(s + "\u00d7" + (s === 1 ? " (real time)" : ""), String(s)));
    $("speed").value = "10";
    const events = D.handovers.map((h) => "t = " + time[h.step].toFixed(1) + " s: the attack passes from group " + h.from + " to group " + h.to);
    events.push("t = " + TEND.toFixed(1) + " s: " + (D.ended ? D.outcome : "the episode was stopped, still running"));
    $("events").textContent = events.join("  \u00b7  ");
  }

  function updateSide(t) {
    const attack = D.attack_group[t], inside = new Set(D.in_range[t]);
    rows.forEach((r, i) => {
      r.tr.className = (groupOf(i) === attack ? "attack" : "") + (inside.has(i) ? " inrange" : "");
      r.group.textContent = groupOf(i) + (groupOf(i) === attack && G > 1 ? " attack" : "");
      r.action.textContent = actionName(i, t);
      r.dist.textContent = dist[i][t].toFixed(1) + " m";
    });
    const n = D.in_range_count[t];
    $("inrange").textContent = n + " / " + D.uavs_to_intercept;
    $("inrange").style.color = n >= D.uavs_to_intercept ? "#2a8a2a" : "";
    $("attack").textContent = String(attack);
    const last = t >= T, name = last ? (D.ended ? D.outcome : "stopped (running)") : "running";
    $("outcome").textContent = name; $("outcome").className = "badge " + (last && D.ended ? D.outcome : "");
    const h = recentHandover(t);
    $("note").textContent = h ? "handover at t = " + time[h.step].toFixed(1) + " s: group " + h.from + " \u2192 group " + h.to : "";
    $("clock").textContent = "t = " + time[t].toFixed(1) + " s of " + TEND.toFixed(1) + " s \u00b7 " +
      (PERIOD > 1 ? "decision " : "step ") + t + " / " + T + (PERIOD > 1 ? " (every " + fmt(PERIOD * DT) + " s)" : "");
  }

  // ---- time --------------------------------------------------------------------------------------------------
  function setStep(t, keepTime) {
    step = Math.max(0, Math.min(T, Math.round(t)));
    if (!keepTime) simTime = time[step];
    $("slider").value = String(step);
    drawField(step); drawPlot(step); updateSide(step);
  }
  function frame(ts) {
    if (!playing) return;
    if (lastTs !== null) simTime += Number($("speed").value) * (ts - lastTs) / 1000;
    lastTs = ts;
    let t = step;
    while (t < T && time[t + 1] <= simTime) t++;
    if (t >= T) { setStep(T, true); pause(); return; }
    if (t !== step) setStep(t, true);
    requestAnimationFrame(frame);
  }
  function play() {
    if (playing) return;
    if (step >= T) setStep(0);
    playing = true; lastTs = null; $("play").textContent = "pause"; requestAnimationFrame(frame);
  }
  function pause() { playing = false; $("play").textContent = "play"; }

  function wire() {
    $("slider").max = String(T);
    $("slider").addEventListener("input", (e) => setStep(Number(e.target.value)));
    $("play").addEventListener("click", () => (playing ? pause() : play()));
    $("back").addEventListener("click", () => { pause(); setStep(step - 1); });
    $("fwd").addEventListener("click", () => { pause(); setStep(step + 1); });
    $("first").addEventListener("click", () => { pause(); setStep(0); });
    $("uav").addEventListener("change", (e) => { selected = Number(e.target.value); buildPlotLayer(); setStep(step, true); });
    document.addEventListener("keydown", (e) => {
      if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
      if (e.key === " ") { e.preventDefault(); playing ? pause() : play(); }
      else if (e.key === "ArrowRight") { pause(); setStep(step + 1); }
      else if (e.key === "ArrowLeft") { pause(); setStep(step - 1); }
      else if (e.key === "Home") { pause(); setStep(0); }
    });
    window.addEventListener("resize", () => { layoutField(); layoutPlot(); setStep(step, true); });
  }

  // Page coordinates (CSS px) of what the last draw put on the field, with the bodies' positions in metres.
  function drawnPositions() {
    const r = $("field").getBoundingClientRect(), ox = r.left + window.scrollX, oy = r.top + window.scrollY;
    const at = (b) => Object.assign({}, b, { px: ox + b.cx, py: oy + b.cy });
    return { step: drawn.step, uavs: drawn.uavs.map(at), enemy: at(drawn.enemy), base: at(drawn.base),
             ghosts: drawn.ghosts.map(at),
             scale_px_per_m: fieldGeo.s };
  }

  $("title").textContent = D.title || "packhunt episode";
  const fromHash = /(?:^#|&)t=(\d+)/.exec(window.location.hash); // file.html#t=120 opens at step 120
  buildSide(); wire(); layoutField(); layoutPlot(); setStep(fromHash ? Number(fromHash[1]) : 0);
  window.viewer = { data: D, setStep: (t) => setStep(t), step: () => step, play: play, pause: pause,
                    playing: () => playing, drawnPositions: drawnPositions, steps: T, dt: DT,
                    time: (t) => time[t] };
})();
