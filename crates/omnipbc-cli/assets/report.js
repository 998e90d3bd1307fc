// omnipbc report.html: the animation of the robot and the time plots, from the JSON in
// <script id="data">. No network, no library. window.omnipbcReport exposes the drawn state
// for tests (it reads the DOM back, not the data).
"use strict";
(function () {
  const NS = "http://www.w3.org/2000/svg";
  const data = JSON.parse(document.getElementById("data").textContent);
  if (data.kind === "sweep") {
    window.omnipbcReport = { kind: "sweep" };
    return;
  }
  const robot = data.robot;
  const tracks = data.tracks;
  const INNER = "#17becf";
  const OUTER = "#ff7f0e";
  const SINGLE = "#555555";

  function el(name, attrs, parent) {
    const e = document.createElementNS(NS, name);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function points(xs, ys, n) {
    const out = [];
    const m = n === undefined ? xs.length : n;
    for (let k = 0; k < m; k++) {
      if (xs[k] !== null && ys[k] !== null) out.push(xs[k] + "," + ys[k]);
    }
    return out.join(" ");
  }

  // ---- the stage: world coordinates in metres, y up ----
  const stage = document.getElementById("stage");
  const reach = robot.contact_outer + robot.wheel_radius + 0.05;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const tr of tracks) {
    for (const key of [["x", "y"], ["x_d", "y_d"]]) {
      const xs = tr[key[0]], ys = tr[key[1]];
      for (let k = 0; k < xs.length; k++) {
        if (xs[k] === null || ys[k] === null) continue;
        x0 = Math.min(x0, xs[k]); x1 = Math.max(x1, xs[k]);
        y0 = Math.min(y0, ys[k]); y1 = Math.max(y1, ys[k]);
      }
    }
  }
  if (!isFinite(x0)) { x0 = -1; x1 = 1; y0 = -1; y1 = 1; }
  x0 -= reach; x1 += reach; y0 -= reach; y1 += reach;
  const span = Math.max(x1 - x0, y1 - y0);
  stage.setAttribute("viewBox", [x0, -y1, x1 - x0, y1 - y0].join(" "));
  const world = el("g", { transform: "scale(1,-1)" }, stage);
  const thin = span / 500;
  // A 10 cm grid.
  const grid = el("g", { stroke: "#eeeeee", "stroke-width": thin }, world);
  for (let gx = Math.ceil(x0 * 10) / 10; gx <= x1; gx += 0.1) {
    el("line", { x1: gx, y1: y0, x2: gx, y2: y1 }, grid);
  }
  for (let gy = Math.ceil(y0 * 10) / 10; gy <= y1; gy += 0.1) {
    el("line", { x1: x0, y1: gy, x2: x1, y2: gy }, grid);
  }
  // The desired path (the first track's; every track follows the same reference).
  el("polyline", {
    points: points(tracks[0].x_d, tracks[0].y_d), fill: "none", stroke: "#bbbbbb",
    "stroke-width": 6 * thin, id: "desired-path"
  }, world);
  const desiredDot = el("circle", { r: 4 * thin, fill: "#888888", id: "desired-pose" }, world);

  const drawn = tracks.map(function (tr, i) {
    el("polyline", {
      points: points(tr.x, tr.y), fill: "none", stroke: tr.color, "stroke-opacity": 0.25,
      "stroke-width": 1.5 * thin
    }, world);
    if (tr.x_hat) {
      el("polyline", {
        points: points(tr.x_hat, tr.y_hat), fill: "none", stroke: tr.color,
        "stroke-dasharray": 6 * thin + " " + 4 * thin, "stroke-width": 1.5 * thin
      }, world);
    }
    const trail = el("polyline", { fill: "none", stroke: tr.color, "stroke-width": 2.5 * thin }, world);
    const g = el("g", { id: "robot-" + i, "data-track": tr.name }, world);
    const body = robot.contact_outer + 0.015;
    el("circle", { r: body, fill: tr.color, "fill-opacity": 0.12, stroke: tr.color, "stroke-width": 2 * thin }, g);
    for (const rad of [robot.contact_inner, robot.contact_outer]) {
      el("circle", {
        r: rad, fill: "none", stroke: "#999999", "stroke-width": thin,
        "stroke-dasharray": 3 * thin + " " + 3 * thin
      }, g);
    }
    el("line", { x1: 0, y1: 0, x2: body, y2: 0, stroke: tr.color, "stroke-width": 3 * thin }, g);
    const wheels = robot.wheel_angles.map(function (a, j) {
      const w = el("g", { id: "wheel-" + i + "-" + j }, g);
      const rect = el("rect", {
        x: -0.0175, y: -robot.wheel_radius, width: 0.035, height: 2 * robot.wheel_radius,
        rx: 0.006, stroke: "#222222", "stroke-width": thin
      }, w);
      // The wheel's number, outside the body, upright in the robot's frame.
      const lx = (body + 0.035) * Math.cos(a), ly = (body + 0.035) * Math.sin(a);
      const label = el("text", {
        x: lx, y: -ly + 0.017, "font-size": 0.05, "text-anchor": "middle",
        transform: "scale(1,-1)", fill: "#222222"
      }, g);
      label.textContent = String(j + 1);
      return { g: w, rect: rect, angle: a };
    });
    return { track: tr, g: g, trail: trail, wheels: wheels };
  });

  // ---- voltages: one bar per wheel and track ----
  const bars = document.getElementById("bars");
  let umax = robot.voltage_limit || 0;
  for (const tr of tracks) for (const u of tr.u) for (const v of u) if (v !== null) umax = Math.max(umax, Math.abs(v));
  if (!(umax > 0)) umax = 1;
  const barEls = tracks.map(function (tr) {
    const row = document.createElement("div");
    row.className = "barrow";
    const name = document.createElement("span");
    name.className = "barname";
    name.textContent = tr.name;
    name.style.color = tr.color;
    row.appendChild(name);
    const cells = [0, 1, 2].map(function (j) {
      const cell = document.createElement("span");
      cell.className = "bar";
      const fill = document.createElement("span");
      fill.className = "fill";
      fill.style.background = tr.color;
      const text = document.createElement("span");
      text.className = "val";
      cell.appendChild(fill);
      cell.appendChild(text);
      row.appendChild(cell);
      return { fill: fill, text: text, j: j };
    });
    bars.appendChild(row);
    return cells;
  });
  const legend = document.getElementById("legend");
  legend.innerHTML = "";
  function swatch(color, text, dashed) {
    const s = document.createElement("span");
    s.className = "sw";
    const b = document.createElement("i");
    b.style.borderTop = "3px " + (dashed ? "dashed " : "solid ") + color;
    s.appendChild(b);
    s.appendChild(document.createTextNode(text));
    legend.appendChild(s);
  }
  swatch("#bbbbbb", "desired path");
  for (const tr of tracks) swatch(tr.color, tr.name + (tr.x_hat ? " (true; dashed: odometry)" : ""));
  if (tracks.some(function (tr) { return tr.L; })) {
    swatch(INNER, "wheel on its inner contact radius");
    swatch(OUTER, "wheel on its outer contact radius");
  }
  swatch("#999999", "contact radii D_in, D_out", true);

  // ---- time plots with a cursor ----
  const plotsEl = document.getElementById("plots");
  function nice(lo, hi, n) {
    const raw = (hi - lo) / n;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map(function (m) { return m * mag; }).find(function (s) { return s >= raw; });
    const ticks = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12 * step; v += step) ticks.push(v);
    const dec = Math.max(0, -Math.floor(Math.log10(step)));
    return { ticks: ticks, dec: dec };
  }
  const cursors = [];
  const W = 900, H = 210, ML = 62, MR = 12, MT = 8, MB = 30;
  for (const p of data.plots) {
    const box = document.createElement("div");
    box.className = "plot";
    const h = document.createElement("h3");
    h.textContent = p.title + " [" + p.unit + "]";
    box.appendChild(h);
    const svg = el("svg", { viewBox: "0 0 " + W + " " + H, class: "chart" });
    box.appendChild(svg);
    let tlo = Infinity, thi = -Infinity, vlo = Infinity, vhi = -Infinity;
    for (const l of p.lines) {
      for (let k = 0; k < l.t.length; k++) {
        if (l.v[k] === null) continue;
        tlo = Math.min(tlo, l.t[k]); thi = Math.max(thi, l.t[k]);
        vlo = Math.min(vlo, l.v[k]); vhi = Math.max(vhi, l.v[k]);
      }
    }
    if (!isFinite(tlo)) { tlo = 0; thi = 1; vlo = -1; vhi = 1; }
    if (thi <= tlo) thi = tlo + 1;
    if (vhi - vlo <= 1e-9 * Math.max(1, Math.abs(vhi))) {
      const pad = Math.abs(vhi) < 1e-6 ? 1 : 0.1 * Math.abs(vhi);
      vlo -= pad; vhi += pad;
    } else {
      const pad = 0.06 * (vhi - vlo);
      vlo -= pad; vhi += pad;
    }
    const X = function (t) { return ML + (t - tlo) / (thi - tlo) * (W - ML - MR); };
    const Y = function (v) { return MT + (vhi - v) / (vhi - vlo) * (H - MT - MB); };
    const axes = el("g", { "font-size": 12, fill: "#333333" }, svg);
    const ty = nice(vlo, vhi, 5), tx = nice(tlo, thi, 10);
    for (const v of ty.ticks) {
      el("line", { x1: ML, x2: W - MR, y1: Y(v), y2: Y(v), stroke: "#eeeeee" }, axes);
      const t = el("text", { x: ML - 6, y: Y(v) + 4, "text-anchor": "end" }, axes);
      t.textContent = (Math.abs(v) < 1e-12 ? 0 : v).toFixed(ty.dec);
    }
    for (const v of tx.ticks) {
      el("line", { x1: X(v), x2: X(v), y1: MT, y2: H - MB, stroke: "#eeeeee" }, axes);
      const t = el("text", { x: X(v), y: H - MB + 16, "text-anchor": "middle" }, axes);
      t.textContent = v.toFixed(tx.dec);
    }
    const xl = el("text", { x: W - MR, y: H - 2, "text-anchor": "end" }, axes);
    xl.textContent = "t [s]";
    el("rect", { x: ML, y: MT, width: W - ML - MR, height: H - MT - MB, fill: "none", stroke: "#999999" }, axes);
    const keys = document.createElement("div");
    keys.className = "keys";
    for (const l of p.lines) {
      const pts = [];
      for (let k = 0; k < l.t.length; k++) {
        if (l.v[k] === null) continue;
        if (p.step && pts.length) pts.push(X(l.t[k]).toFixed(1) + "," + pts[pts.length - 1].split(",")[1]);
        pts.push(X(l.t[k]).toFixed(1) + "," + Y(l.v[k]).toFixed(1));
      }
      const wide = l.color === "#aaaaaa";
      el("polyline", {
        points: pts.join(" "), fill: "none", stroke: l.color, "stroke-width": wide ? 4 : 1.5,
        "stroke-linejoin": "round"
      }, svg);
      const s = document.createElement("span");
      s.className = "sw";
      const b = document.createElement("i");
      b.style.borderTop = (wide ? "5px" : "3px") + " solid " + l.color;
      s.appendChild(b);
      s.appendChild(document.createTextNode(l.name));
      keys.appendChild(s);
    }
    const cur = el("line", { y1: MT, y2: H - MB, stroke: "#000000", "stroke-width": 1, "stroke-dasharray": "4 3" }, svg);
    cursors.push({ line: cur, X: X });
    box.appendChild(keys);
    plotsEl.appendChild(box);
  }

  // ---- the player ----
  const master = tracks[0];
  const n = master.t.length;
  const slider = document.getElementById("slider");
  const timeEl = document.getElementById("time");
  const playBtn = document.getElementById("play");
  const speedEl = document.getElementById("speed");
  slider.max = String(n - 1);
  let frame = 0, playing = false, simTime = 0, last = null;

  // The frame of track `tr` at time t: the last one at or before t.
  function frameAt(tr, t) {
    let lo = 0, hi = tr.t.length - 1;
    if (t >= tr.t[hi]) return hi;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (tr.t[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  function show(k) {
    frame = Math.max(0, Math.min(n - 1, k));
    const t = master.t[frame];
    slider.value = String(frame);
    timeEl.textContent = "t = " + t.toFixed(2) + " s";
    timeEl.setAttribute("data-t", String(t));
    if (master.x_d[frame] !== null) {
      desiredDot.setAttribute("cx", master.x_d[frame]);
      desiredDot.setAttribute("cy", master.y_d[frame]);
    }
    drawn.forEach(function (d, i) {
      const tr = d.track;
      const j = frameAt(tr, t);
      if (tr.x[j] !== null && tr.y[j] !== null && tr.theta[j] !== null) {
        d.g.setAttribute("transform", "translate(" + tr.x[j] + " " + tr.y[j] + ") rotate(" + (tr.theta[j] * 180 / Math.PI) + ")");
      }
      d.g.setAttribute("data-row", String(tr.row[j]));
      d.trail.setAttribute("points", points(tr.x, tr.y, j + 1));
      d.wheels.forEach(function (w, wi) {
        let L = (robot.contact_inner + robot.contact_outer) / 2;
        let color = SINGLE;
        if (tr.L && tr.L[wi][j] !== null) {
          L = tr.L[wi][j];
          if (robot.contact_outer > robot.contact_inner) {
            color = Math.abs(L - robot.contact_inner) <= Math.abs(L - robot.contact_outer) ? INNER : OUTER;
          }
        }
        w.g.setAttribute("transform", "rotate(" + (w.angle * 180 / Math.PI) + ") translate(" + L + " 0)");
        w.g.setAttribute("data-contact-radius", String(L));
        w.rect.setAttribute("fill", color);
      });
      barEls[i].forEach(function (c) {
        const v = tr.u[c.j][j];
        const f = v === null ? 0 : v / umax;
        c.fill.style.left = (50 + Math.min(0, f) * 50) + "%";
        c.fill.style.width = (Math.abs(f) * 50) + "%";
        c.text.textContent = "u" + (c.j + 1) + " " + (v === null ? "-" : v.toFixed(2) + " V");
      });
    });
    for (const c of cursors) {
      c.line.setAttribute("x1", c.X(t));
      c.line.setAttribute("x2", c.X(t));
    }
  }

  function tick(now) {
    if (!playing) return;
    if (last !== null) simTime += (now - last) / 1000 * Number(speedEl.value);
    last = now;
    const k = frameAt(master, simTime);
    show(k);
    if (k >= n - 1) { setPlaying(false); return; }
    requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    playing = on;
    playBtn.textContent = on ? "Pause" : "Play";
    if (on) {
      if (frame >= n - 1) frame = 0;
      simTime = master.t[frame];
      last = null;
      requestAnimationFrame(tick);
    }
  }
  playBtn.addEventListener("click", function () { setPlaying(!playing); });
  slider.addEventListener("input", function () {
    show(Number(slider.value));
    simTime = master.t[frame];
  });
  show(0);

  function parsePose(g) {
    const m = /translate\(([^ ]+) ([^)]+)\) rotate\(([^)]+)\)/.exec(g.getAttribute("transform") || "");
    if (!m) return null;
    return { x: Number(m[1]), y: Number(m[2]), theta: Number(m[3]) * Math.PI / 180 };
  }
  window.omnipbcReport = {
    kind: data.kind,
    frames: n,
    tracks: tracks.length,
    // The pose drawn for track i, read back from the SVG's transform attribute.
    drawnPose: function (i) { return parsePose(document.getElementById("robot-" + i)); },
    // The time shown, read back from the page.
    shownTime: function () { return Number(timeEl.getAttribute("data-t")); },
    // The contact radius drawn for wheel j of track i, m.
    drawnContactRadius: function (i, j) {
      return Number(document.getElementById("wheel-" + i + "-" + j).getAttribute("data-contact-radius"));
    },
    playing: function () { return playing; }
  };
})();
