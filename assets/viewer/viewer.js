// pantoscope output viewer: maps drawn on canvases from the embedded cell data, to explore.
// Plain JavaScript, no libraries, nothing loaded from anywhere but the page's own server.
"use strict";
(function () {
  const t0 = performance.now();
  const DATA = JSON.parse(document.getElementById("data").textContent);
  const tParsed = performance.now();
  const hover = document.getElementById("hover");
  // Served by `pantoscope serve`, the page can ask its server for a cell's modes and history.
  const SERVED = location.protocol === "http:" || location.protocol === "https:";
  const M = { l: 74, r: 14, t: 26, b: 44 }; // plot margins (px)

  // The same piecewise-linear ramps as the PNG renderer (render::heatmap::ramp).
  function ramp(stops, t) {
    t = Number.isFinite(t) ? Math.min(1, Math.max(0, t)) : 0;
    const x = t * (stops.length - 1);
    const i = Math.min(Math.floor(x), stops.length - 2), f = x - i;
    const a = stops[i], b = stops[i + 1];
    return [0, 1, 2].map((k) => Math.round(a[k] + (b[k] - a[k]) * f));
  }
  function colorOf(scale, v) {
    if (v === null || v === undefined || !Number.isFinite(v)) return DATA.missing;
    if (scale.kind === "diverging") {
      const end = v >= 0 ? scale.hi : -scale.lo;
      const u = end > 0 ? Math.min(1, Math.max(-1, v / end)) : 0;
      return ramp(DATA.stops.rdbu, 0.5 * (1 - u));
    }
    if (scale.kind === "sequential") {
      return ramp(DATA.stops.viridis, scale.hi > scale.lo ? (v - scale.lo) / (scale.hi - scale.lo) : 0);
    }
    return scale.colors[Math.trunc(v)] || DATA.missing;
  }
  // Four significant digits, exponent form outside 1e-3..1e5; never float noise.
  function fmt(v) {
    if (v === null || v === undefined || !Number.isFinite(v)) return "–";
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return Number(v.toPrecision(4)).toExponential();
    return String(Number(v.toPrecision(4)));
  }
  function unitText(u) { return u && u !== "-" ? " " + u : ""; }
  function axisTitle(a) { return a.symbol + " [" + a.unit + "]"; }
  function colValue(col, c) {
    if (col.num) return col.num[c];
    return col.strings[col.codes[c]];
  }
  // Fractional index of value v along an axis (its values in order): cells are drawn in
  // index space, so log and linear axes both map exactly onto their cells.
  function findex(values, v) {
    const n = values.length;
    if (n === 1) return 0;
    const asc = values[n - 1] >= values[0];
    for (let i = 0; i < n - 1; i++) {
      const a = values[i], b = values[i + 1];
      if ((asc && v >= a && v <= b) || (!asc && v <= a && v >= b)) return i + (b === a ? 0 : (v - a) / (b - a));
    }
    const first = asc ? v < values[0] : v > values[0];
    return first ? -0.5 : n - 0.5;
  }
  // The value at a fractional index (inverse of findex inside the axis).
  function valueAt(values, u) {
    const n = values.length;
    if (n === 1) return values[0];
    const x = Math.min(n - 1, Math.max(0, u));
    const i = Math.min(Math.floor(x), n - 2), f = x - i;
    return values[i] + (values[i + 1] - values[i]) * f;
  }
  // Round tick values in [lo, hi]: 1-2-5 steps, or decades on a log axis.
  function niceTicks(lo, hi, log, n) {
    if (lo > hi) [lo, hi] = [hi, lo];
    // A range of a few ulps has no round ticks (and would never end the loop below).
    if (!(hi > lo) || hi - lo <= 1e-9 * Math.max(Math.abs(lo), Math.abs(hi))) return [lo];
    if (log && lo > 0) {
      const t = [];
      const d0 = Math.floor(Math.log10(lo)), d1 = Math.ceil(Math.log10(hi));
      const ms = d1 - d0 > 3 ? [1] : [1, 2, 5];
      for (let d = d0; d <= d1; d++) for (const m of ms) { const x = m * Math.pow(10, d); if (x >= lo * (1 - 1e-9) && x <= hi * (1 + 1e-9)) t.push(x); }
      if (t.length >= 2) return t;
    }
    const raw = (hi - lo) / n, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw);
    const t = [];
    for (let k = Math.ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; k++) t.push(Math.abs(k * step) < step * 1e-9 ? 0 : k * step);
    return t;
  }
  function strides(axes) {
    const s = axes.map(() => 1);
    for (let k = axes.length - 2; k >= 0; k--) s[k] = s[k + 1] * axes[k + 1].values.length;
    return s;
  }
  // A shell word: quoted where it holds anything but plain characters.
  function shq(s) {
    s = String(s);
    return /^[A-Za-z0-9_.,:=\/+@%-]+$/.test(s) ? s : "'" + s.replace(/'/g, "'\\''") + "'";
  }
  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function download(name, href) {
    const a = el("a");
    a.href = href; a.download = name;
    document.body.appendChild(a); a.click(); a.remove();
  }
  function csvField(v) {
    if (typeof v === "number") return Number.isFinite(v) ? String(v) : "";
    const s = v === null || v === undefined ? "" : String(v);
    return /[",\n]/.test(s) ? '"' + s.replace(/"/g, '""') + '"' : s;
  }
  function folderOfPage() {
    return decodeURIComponent(location.pathname.replace(/\/index\.html$/, "").replace(/\/$/, "")) || ".";
  }

  function buildMapSet(map, mi, root) {
    const axes = map.axes, st = strides(axes), na = axes.length;
    const box = el("div", "mapset");
    box.id = "mapset-" + mi;
    root.appendChild(box);
    box.appendChild(el("h3", "", map.title));
    const controls = el("div", "controls"), tools = el("div", "controls tools");
    const row = el("div", "maprow"), panelsDiv = el("div", "panels"), barDiv = el("div", "colorbar");
    const legendDiv = el("div", "legend"), sliceDiv = el("div", "slices"), cellDiv = el("div", "cell");
    cellDiv.id = "cell-" + mi;
    row.appendChild(panelsDiv); row.appendChild(barDiv);
    [controls, tools, row, legendDiv, sliceDiv, cellDiv].forEach((e) => box.appendChild(e));
    const curveKinds = new Set(map.panels.flatMap((p) => p.curves.map((c) => c.kind)));
    const state = {
      q: 0, xa: 0, ya: na > 1 ? 1 : -1, idx: axes.map(() => 0),
      multiples: false, view: null, range: {}, diff: 0, sel: null,
    };
    const imageCache = new Map();
    const others = () => axes.map((_, k) => k).filter((k) => k !== state.xa && k !== state.ya);
    const n = (k) => (k >= 0 ? axes[k].values.length : 1);
    const fullView = () => ({ u0: -0.5, u1: n(state.xa) - 0.5, v0: -0.5, v1: n(state.ya) - 0.5 });

    // --- controls ---
    function labelled(text, input) {
      const l = el("label");
      l.appendChild(document.createTextNode(text + " "));
      l.appendChild(input);
      return l;
    }
    function select(id, options, value, onchange) {
      const s = el("select");
      s.id = id;
      options.forEach(([v, t]) => { const o = el("option", "", t); o.value = v; s.appendChild(o); });
      s.value = value;
      s.onchange = () => onchange(s.value);
      return s;
    }
    controls.appendChild(labelled("quantity", select("quantity-" + mi, map.quantities.map((q, i) => [i, q.label || q.key]), 0, (v) => { state.q = Number(v); drawAll(); })));
    if (na > 1) {
      const opts = axes.map((a, k) => [k, axisTitle(a)]);
      const sx = select("xaxis-" + mi, opts, 0, (v) => pickAxes(Number(v), state.ya));
      const sy = select("yaxis-" + mi, opts, 1, (v) => pickAxes(state.xa, Number(v)));
      controls.appendChild(labelled("x", sx));
      controls.appendChild(labelled("y", sy));
      state.axisSelects = [sx, sy];
    }
    function pickAxes(x, y) {
      // Choosing the other selector's axis swaps the two.
      if (x === y) { if (x === state.xa) x = state.ya; else y = state.xa; }
      state.xa = x; state.ya = y; state.view = null; state.sel = null;
      state.axisSelects[0].value = x; state.axisSelects[1].value = y;
      buildSliders(); drawAll();
    }
    const multiplesLabel = el("label"), multiplesBox = el("input");
    multiplesBox.type = "checkbox";
    multiplesLabel.appendChild(multiplesBox);
    const multiplesText = document.createTextNode("");
    multiplesLabel.appendChild(multiplesText);
    multiplesBox.onchange = () => { state.multiples = multiplesBox.checked; drawAll(); };
    controls.appendChild(multiplesLabel);
    const slidersDiv = el("span", "sliders");
    controls.appendChild(slidersDiv);
    let sliders = [];
    function buildSliders() {
      slidersDiv.innerHTML = "";
      sliders = others().map((k) => {
        const ax = axes[k];
        const r = el("input");
        r.type = "range"; r.min = 0; r.max = ax.values.length - 1; r.value = state.idx[k]; r.id = "slider-" + mi + "-" + k;
        const out = el("span");
        const l = labelled(ax.symbol, r);
        l.appendChild(out);
        slidersDiv.appendChild(l);
        r.oninput = () => { state.idx[k] = Number(r.value); state.sel = null; drawAll(); };
        return { l, r, out, ax, k };
      });
      const o = others();
      const canMultiply = o.length > 0 && axes[o[0]].values.length <= 16;
      multiplesLabel.style.display = canMultiply ? "" : "none";
      multiplesText.textContent = canMultiply ? " small multiples over " + axes[o[0]].symbol : "";
      if (!canMultiply) state.multiples = false;
      multiplesBox.checked = state.multiples;
    }
    if (na > 2) { state.multiples = axes[2].values.length <= 16; }
    buildSliders();

    // Colour range of numeric quantities, against the colour bar.
    const lo = el("input"), hi = el("input"), rangeReset = el("button", "", "reset range");
    [lo, hi].forEach((i) => { i.type = "number"; i.step = "any"; i.size = 8; });
    lo.id = "range-lo-" + mi; hi.id = "range-hi-" + mi;
    const rangeLabel = el("span", "range");
    rangeLabel.appendChild(labelled("colour range", lo));
    rangeLabel.appendChild(labelled("to", hi));
    rangeLabel.appendChild(rangeReset);
    tools.appendChild(rangeLabel);
    // The range's key: a difference has its own.
    const rangeKey = () => (state.diff > 0 ? "Δ" : "") + map.quantities[state.q].key;
    function setRange() {
      const kind = state.diff > 0 ? "diverging" : map.quantities[state.q].scale.kind;
      const a = Number(lo.value), b = Number(hi.value);
      const ok = lo.value !== "" && hi.value !== "" && Number.isFinite(a) && Number.isFinite(b) && b > a && (kind !== "diverging" || (a < 0 && b > 0));
      lo.classList.toggle("bad", !ok); hi.classList.toggle("bad", !ok);
      lo.title = hi.title = ok ? "" : (kind === "diverging" ? "expected low < 0 < high (the white point is 0)" : "expected low < high");
      if (ok) { state.range[rangeKey()] = { lo: a, hi: b }; drawAll(); }
    }
    lo.onchange = setRange; hi.onchange = setRange;
    rangeReset.onclick = () => { delete state.range[rangeKey()]; drawAll(); };

    // Zoom: wheel or buttons; pan: drag; reset.
    const zin = el("button", "", "zoom in"), zout = el("button", "", "zoom out"), zreset = el("button", "", "reset view");
    zin.id = "zoom-in-" + mi; zout.id = "zoom-out-" + mi; zreset.id = "zoom-reset-" + mi;
    [zin, zout, zreset].forEach((b) => tools.appendChild(b));
    zin.onclick = () => zoomAt(0.5, 0.5, 1 / 1.5);
    zout.onclick = () => zoomAt(0.5, 0.5, 1.5);
    zreset.onclick = () => { state.view = null; drawAll(); };
    let diffSel = null;
    if (map.panels.length > 1) {
      const opts = [[0, "each design"]].concat(map.panels.slice(1).map((p, i) => [i + 1, "difference: " + p.title + " − " + map.panels[0].title]));
      diffSel = select("diff-" + mi, opts, 0, (v) => { state.diff = Number(v); drawAll(); });
      tools.appendChild(labelled("show", diffSel));
    }
    const pngBtn = el("button", "", "save view (PNG)"), csvBtn = el("button", "", "save cells in view (CSV)");
    tools.appendChild(pngBtn); tools.appendChild(csvBtn);
    pngBtn.onclick = () => download((map.title || "map").replace(/[^A-Za-z0-9_-]+/g, "_") + "-view.png", viewPng());
    csvBtn.onclick = () => download((map.title || "map").replace(/[^A-Za-z0-9_-]+/g, "_") + "-cells.csv", URL.createObjectURL(new Blob([viewCsv()], { type: "text/csv" })));

    function zoomAt(fx, fy, factor) {
      const v = state.view || fullView(), f = fullView();
      const cu = v.u0 + fx * (v.u1 - v.u0), cv = v.v1 - fy * (v.v1 - v.v0);
      const clamp = (a0, a1, b0, b1) => {
        let w = Math.min(b1 - b0, Math.max(1, a1 - a0));
        let s = Math.min(Math.max(a0, b0), b1 - w);
        return [s, s + w];
      };
      const [u0, u1] = clamp(cu - (cu - v.u0) * factor, cu + (v.u1 - cu) * factor, f.u0, f.u1);
      const [v0, v1] = state.ya >= 0 ? clamp(cv - (cv - v.v0) * factor, cv + (v.v1 - cv) * factor, f.v0, f.v1) : [f.v0, f.v1];
      state.view = { u0, u1, v0, v1 };
      drawAll();
    }
    function panBy(du, dv) {
      const v = state.view || fullView(), f = fullView();
      const sh = (a0, a1, d, b0, b1) => { const w = a1 - a0; const s = Math.min(Math.max(a0 + d, b0), b1 - w); return [s, s + w]; };
      const [u0, u1] = sh(v.u0, v.u1, du, f.u0, f.u1);
      const [v0, v1] = sh(v.v0, v.v1, dv, f.v0, f.v1);
      state.view = { u0, u1, v0, v1 };
      drawAll();
    }

    // --- the quantity of a panel, or a difference of two ---
    function quantityOf(panel) {
      const q = map.quantities[state.q];
      const col = panel.columns.find((c) => c.key === q.key);
      let scale = q.scale;
      const r = state.range[q.key];
      if (r && scale.kind !== "categories") scale = Object.assign({}, scale, { lo: r.lo, hi: r.hi });
      return { q, col, scale, value: (c) => (col && col.num ? col.num[c] : null) };
    }
    let diffScale = null;
    function diffQuantity() {
      const q = map.quantities[state.q];
      const a = map.panels[0].columns.find((c) => c.key === q.key), b = map.panels[state.diff].columns.find((c) => c.key === q.key);
      if (q.scale.kind === "categories") {
        const scale = { kind: "categories", names: ["same " + (q.label || q.key), "changed"], colors: [[235, 235, 235], [203, 24, 29]] };
        return { q, scale, label: "changed between designs", value: (c) => (a && b && Number.isFinite(a.num[c]) && Number.isFinite(b.num[c]) ? (a.num[c] === b.num[c] ? 0 : 1) : null) };
      }
      const value = (c) => (a && b && Number.isFinite(a.num[c]) && Number.isFinite(b.num[c]) ? b.num[c] - a.num[c] : null);
      if (!diffScale || diffScale.key !== q.key + "/" + state.diff) {
        let m = 0;
        const total = axes.reduce((p, ax) => p * ax.values.length, 1);
        for (let c = 0; c < total; c++) { const d = value(c); if (d !== null) m = Math.max(m, Math.abs(d)); }
        diffScale = { key: q.key + "/" + state.diff, m: m > 0 ? m : 1 };
      }
      let scale = { kind: "diverging", lo: -diffScale.m, hi: diffScale.m, label: "Δ " + (q.label || q.key) + ", symmetric" };
      const r = state.range["Δ" + q.key];
      if (r) scale = Object.assign({}, scale, { lo: r.lo, hi: r.hi });
      return { q, scale, label: "Δ " + (q.label || q.key), value };
    }

    function cellOf(ix, iy, idx) {
      const i = idx.slice();
      i[state.xa] = ix;
      if (state.ya >= 0) i[state.ya] = iy;
      return i.reduce((s, v, k) => s + v * st[k], 0);
    }
    // Boundary curves and points are stored over axes 0 and 1; drawn where those are mapped.
    function mappedPair() {
      if (state.xa === 0 && state.ya === 1) return "xy";
      if (state.xa === 1 && state.ya === 0) return "yx";
      return null;
    }
    function sliceIndexOf(idx) {
      let s = 0;
      for (let k = 2; k < na; k++) s = s * axes[k].values.length + idx[k];
      return s;
    }

    // Plot size from the data: one pixel a cell at least up to 1000 columns, whole pixels a
    // cell where there are few.
    function plotSize(small) {
      const base = small ? [300, 225] : [480, 360];
      const fit = (cells, b, max) => (cells >= b ? Math.min(cells, max) : cells * Math.max(1, Math.floor(b / cells)));
      return [fit(n(state.xa), base[0], small ? 500 : 1000), state.ya >= 0 ? fit(n(state.ya), base[1], small ? 400 : 800) : 60];
    }

    function drawPanel(pi, idx, small, title) {
      const panel = map.panels[pi];
      const Q = state.diff > 0 ? diffQuantity() : quantityOf(panel);
      const nx = n(state.xa), ny = n(state.ya);
      const [pw, ph] = plotSize(small);
      const v = state.view || fullView();
      const cv = el("canvas", "map");
      cv.width = M.l + pw + M.r; cv.height = M.t + ph + M.b;
      cv.dataset.plot = [M.l, M.t, pw, ph].join(",");
      cv.dataset.nx = nx; cv.dataset.ny = ny; cv.dataset.panel = pi;
      cv.dataset.idx = idx.join(",");
      cv.dataset.view = [v.u0, v.u1, v.v0, v.v1].map((x) => x.toFixed(3)).join(",");
      const g = cv.getContext("2d");
      g.fillStyle = "#fff"; g.fillRect(0, 0, cv.width, cv.height);
      // The cells as an image, one pixel a cell, kept while only the view changes (pan, zoom).
      const ckey = [pi, idx.join("."), state.xa, state.ya, state.q, state.diff, JSON.stringify(Q.scale)].join("|");
      let tmp = imageCache.get(ckey);
      if (!tmp) {
        const img = g.createImageData(nx, ny);
        for (let iy = 0; iy < ny; iy++) {
          for (let ix = 0; ix < nx; ix++) {
            const rgb = colorOf(Q.scale, Q.value(cellOf(ix, iy, idx)));
            const o = 4 * ((ny - 1 - iy) * nx + ix);
            img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
          }
        }
        tmp = el("canvas");
        tmp.width = nx; tmp.height = ny;
        tmp.getContext("2d").putImageData(img, 0, 0);
        if (imageCache.size >= 48) imageCache.delete(imageCache.keys().next().value);
        imageCache.set(ckey, tmp);
      }
      g.imageSmoothingEnabled = false;
      // The view in index space [u0, u1] x [v0, v1]; image column i spans i - 0.5 .. i + 0.5.
      g.drawImage(tmp, v.u0 + 0.5, ny - 0.5 - v.v1, v.u1 - v.u0, v.v1 - v.v0, M.l, M.t, pw, ph);
      const px = (u) => M.l + ((u - v.u0) * pw) / (v.u1 - v.u0);
      const py = (w) => M.t + ph - ((w - v.v0) * ph) / (v.v1 - v.v0);
      const xv = (x) => px(findex(axes[state.xa].values, x));
      const yv = (y) => (state.ya >= 0 ? py(findex(axes[state.ya].values, y)) : M.t + ph / 2);
      g.save();
      g.beginPath(); g.rect(M.l, M.t, pw, ph); g.clip();
      // mu = 0: where the running direction flips (KB on one side, KF on the other).
      [[state.xa, true], [state.ya, false]].forEach(([k, isX]) => {
        if (k < 0 || axes[k].name !== "mu") return;
        const vals = axes[k].values;
        if (!(Math.min(vals[0], vals[vals.length - 1]) < 0 && Math.max(vals[0], vals[vals.length - 1]) > 0)) return;
        g.setLineDash([3, 3]); g.strokeStyle = "#444"; g.lineWidth = 1;
        g.beginPath();
        if (isX) { const x = xv(0); g.moveTo(x, M.t); g.lineTo(x, M.t + ph); } else { const y = yv(0); g.moveTo(M.l, y); g.lineTo(M.l + pw, y); }
        g.stroke(); g.setLineDash([]);
        // Its label on a light box: legible on any colour of the map.
        g.font = "11px DejaVu Sans, sans-serif"; g.textAlign = "left";
        const [lx, ly] = isX ? [xv(0) + 3, M.t + 3] : [M.l + 3, yv(0) - 16];
        g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(lx, ly, g.measureText("μ = 0").width + 6, 14);
        g.fillStyle = "#000"; g.fillText("μ = 0", lx + 3, ly + 11);
      });
      const pair = mappedPair();
      if (pair && state.diff === 0) {
        const at = (p) => (pair === "xy" ? [xv(p[0]), yv(p[1])] : [xv(p[1]), yv(p[0])]);
        const slice = sliceIndexOf(idx);
        for (const cu of panel.curves) {
          if (cu.slice !== slice || cu.points.length === 0) continue;
          const path = () => { g.beginPath(); cu.points.forEach((p, i) => { const [x, y] = at(p); if (i) g.lineTo(x, y); else g.moveTo(x, y); }); };
          if (cu.kind === "nonlinear") {
            path(); g.setLineDash([]); g.strokeStyle = "#fff"; g.lineWidth = 3; g.stroke();
            path(); g.setLineDash([7, 5]); g.strokeStyle = "#000"; g.lineWidth = 2; g.stroke(); g.setLineDash([]);
          } else {
            path(); g.strokeStyle = "#000"; g.lineWidth = 2.5; g.stroke();
          }
        }
        // Measured points: filled = observed unstable, open = stable (shape, not colour).
        for (const p of map.points || []) {
          const [x, y] = at(p);
          g.beginPath(); g.arc(x, y, 5, 0, 2 * Math.PI);
          g.lineWidth = 2; g.strokeStyle = "#fff"; g.stroke();
          g.lineWidth = 1.5; g.strokeStyle = "#000";
          if (p[2]) { g.fillStyle = "#000"; g.fill(); } else { g.fillStyle = "#fff"; g.fill(); }
          g.stroke();
        }
      }
      // The selected cell.
      if (state.sel && state.sel.panel === pi) {
        const si = state.sel.idx;
        const same = si.every((x, k) => k === state.xa || k === state.ya || x === idx[k]);
        if (same) {
          const x0 = px(si[state.xa] - 0.5), x1 = px(si[state.xa] + 0.5);
          const y0 = state.ya >= 0 ? py(si[state.ya] + 0.5) : M.t, y1 = state.ya >= 0 ? py(si[state.ya] - 0.5) : M.t + ph;
          g.lineWidth = 2; g.strokeStyle = "#fff"; g.strokeRect(x0 - 1, y0 - 1, x1 - x0 + 2, y1 - y0 + 2);
          g.lineWidth = 1; g.strokeStyle = "#000"; g.strokeRect(x0 - 2.5, y0 - 2.5, x1 - x0 + 5, y1 - y0 + 5);
        }
      }
      g.restore();
      g.strokeStyle = "#000"; g.lineWidth = 1; g.strokeRect(M.l + 0.5, M.t + 0.5, pw - 1, ph - 1);
      // Axes: round ticks inside the view, labels with symbols and units.
      g.fillStyle = "#000"; g.font = "11px DejaVu Sans, sans-serif"; g.textAlign = "center";
      const ax = axes[state.xa];
      const xt = niceTicks(valueAt(ax.values, v.u0), valueAt(ax.values, v.u1), ax.log, small ? 4 : 6);
      for (const t of xt) {
        const x = xv(t);
        if (x < M.l - 0.5 || x > M.l + pw + 0.5) continue;
        g.fillRect(x, M.t + ph, 1, 4);
        g.fillText(fmt(t), x, M.t + ph + 15);
      }
      g.fillText(axisTitle(ax), M.l + pw / 2, M.t + ph + 34);
      if (state.ya >= 0) {
        const ay = axes[state.ya];
        g.textAlign = "right";
        for (const t of niceTicks(valueAt(ay.values, v.v0), valueAt(ay.values, v.v1), ay.log, small ? 4 : 6)) {
          const y = yv(t);
          if (y < M.t - 0.5 || y > M.t + ph + 0.5) continue;
          g.fillRect(M.l - 4, y, 4, 1);
          g.fillText(fmt(t), M.l - 6, y + 4);
        }
        g.save(); g.translate(12, M.t + ph / 2); g.rotate(-Math.PI / 2); g.textAlign = "center";
        g.fillText(axisTitle(ay), 0, 0); g.restore();
      }
      g.textAlign = "center"; g.font = "13px DejaVu Sans, sans-serif";
      const head = state.diff > 0 ? Q.label + ": " + map.panels[state.diff].title + " − " + map.panels[0].title : title;
      g.fillText(head, M.l + pw / 2, 17, pw + M.l);

      // Pointer: hover, click (select), drag (pan), wheel (zoom).
      const cellAt = (ev) => {
        const r = cv.getBoundingClientRect();
        const x = ev.clientX - r.left - M.l, y = ev.clientY - r.top - M.t;
        if (x < 0 || y < 0 || x >= pw || y >= ph) return null;
        const u = v.u0 + (x / pw) * (v.u1 - v.u0), w = v.v1 - (y / ph) * (v.v1 - v.v0);
        const ix = Math.min(nx - 1, Math.max(0, Math.floor(u + 0.5))), iy = Math.min(ny - 1, Math.max(0, Math.floor(w + 0.5)));
        const i = idx.slice(); i[state.xa] = ix; if (state.ya >= 0) i[state.ya] = iy;
        return { c: cellOf(ix, iy, idx), idx: i, fx: x / pw, fy: y / ph };
      };
      cv.addEventListener("mousemove", (ev) => {
        if (state.drag) return; // the window's handler pans
        const h = cellAt(ev);
        if (h) showCell(ev, pi, h.c, Q); else hover.style.display = "none";
      });
      cv.addEventListener("mousedown", (ev) => {
        if (ev.button !== 0) return;
        state.dragged = false;
        state.drag = { x: ev.clientX, y: ev.clientY, moved: false, pw, ph };
        ev.preventDefault();
      });
      cv.addEventListener("mouseleave", () => { hover.style.display = "none"; });
      cv.addEventListener("click", (ev) => {
        if (state.dragged) { state.dragged = false; return; }
        const h = cellAt(ev);
        if (h) selectCell(pi, h.c, h.idx);
      });
      cv.addEventListener("wheel", (ev) => {
        const h = cellAt(ev);
        if (!h) return;
        ev.preventDefault();
        zoomAt(h.fx, h.fy, ev.deltaY < 0 ? 1 / 1.25 : 1.25);
      }, { passive: false });
      return cv;
    }

    // A drag that starts on a map pans it, wherever the pointer goes; a click without movement
    // selects a cell.
    window.addEventListener("mousemove", (ev) => {
      const d = state.drag;
      if (!d) return;
      if (!(ev.buttons & 1)) { state.drag = null; return; }
      const dx = ev.clientX - d.x, dy = ev.clientY - d.y;
      if (!d.moved && Math.abs(dx) + Math.abs(dy) <= 3) return;
      d.moved = true;
      hover.style.display = "none";
      const v = state.view || fullView();
      d.x = ev.clientX; d.y = ev.clientY;
      panBy((-dx * (v.u1 - v.u0)) / d.pw, state.ya >= 0 ? (dy * (v.v1 - v.v0)) / d.ph : 0);
    });
    window.addEventListener("mouseup", () => {
      if (state.drag && state.drag.moved) state.dragged = true;
      state.drag = null;
    });

    function cellLines(pi, c, Q) {
      const panel = map.panels[pi];
      const idx = axes.map((a, k) => Math.floor(c / st[k]) % a.values.length);
      const lines = (panel.title ? [panel.title] : []).concat(["cell " + c]);
      axes.forEach((a, k) => lines.push(a.symbol + " = " + fmt(a.values[idx[k]]) + unitText(a.unit)));
      if (Q && state.diff > 0) {
        lines.push(Q.label + ": " + (Q.q.scale.kind === "categories" ? (Q.value(c) ? "changed" : "same") : fmt(Q.value(c))));
        [0, state.diff].forEach((p) => {
          const col = map.panels[p].columns.find((x) => x.key === Q.q.key);
          if (col && col.num) lines.push("  " + map.panels[p].title + ": " + fmt(col.num[c]));
        });
        [0, state.diff].forEach((p) => {
          const cc = map.panels[p].columns.find((x) => x.key === "class");
          const t = cc ? colValue(cc, c) : "";
          if (t) lines.push("  " + map.panels[p].title + ": " + t);
        });
        return lines;
      }
      for (const col of panel.columns) {
        if (!col.label) continue; // a drawing code, not a value
        const val = colValue(col, c);
        if (col.num) lines.push(col.label + ": " + fmt(val));
        else if (val) lines.push(col.label + ": " + val);
      }
      return lines;
    }
    function showCell(ev, pi, c, Q) {
      hover.textContent = cellLines(pi, c, Q).join("\n");
      hover.dataset.cell = c;
      hover.style.display = "block";
      const w = hover.offsetWidth, h = hover.offsetHeight;
      const x = ev.clientX + 14 + w > innerWidth ? ev.clientX - 14 - w : ev.clientX + 14;
      const y = ev.clientY + 10 + h > innerHeight ? ev.clientY - 10 - h : ev.clientY + 10;
      hover.style.left = Math.max(0, x) + "px";
      hover.style.top = Math.max(0, y) + "px";
    }

    // --- colour bar ---
    function drawBar() {
      barDiv.innerHTML = "";
      const Q = state.diff > 0 ? diffQuantity() : quantityOf(map.panels[0]);
      const s = Q.scale;
      const label = state.diff > 0 ? s.label || Q.label : s.label || Q.q.label;
      const q = map.quantities[state.q];
      const key = rangeKey();
      if (s.kind === "categories") {
        lo.disabled = hi.disabled = rangeReset.disabled = true;
        lo.value = hi.value = "";
        barDiv.appendChild(el("div", "barlabel", label || q.label));
        s.names.forEach((nm, i) => {
          const d = el("div", "item"), sw = el("span", "sw");
          sw.style.background = "rgb(" + s.colors[i].join(",") + ")";
          d.appendChild(sw); d.appendChild(document.createTextNode(nm)); barDiv.appendChild(d);
        });
      } else {
        lo.disabled = hi.disabled = rangeReset.disabled = false;
        const r = state.range[key];
        if (document.activeElement !== lo) lo.value = r ? r.lo : Number(s.lo.toPrecision(6));
        if (document.activeElement !== hi) hi.value = r ? r.hi : Number(s.hi.toPrecision(6));
        const [, ph] = plotSize(false);
        const H = Math.max(160, Math.min(ph, 420)), W = 120, top = M.t, bw = 18;
        const cv = el("canvas", "bar");
        cv.width = W; cv.height = top + H + 30;
        cv.id = "colorbar-" + mi;
        const g = cv.getContext("2d");
        g.fillStyle = "#fff"; g.fillRect(0, 0, W, cv.height);
        for (let y = 0; y < H; y++) {
          const val = s.hi - ((y + 0.5) / H) * (s.hi - s.lo);
          g.fillStyle = "rgb(" + colorOf(s, val).join(",") + ")";
          g.fillRect(6, top + y, bw, 1);
        }
        g.strokeStyle = "#000"; g.strokeRect(6.5, top + 0.5, bw, H - 1);
        g.fillStyle = "#000"; g.font = "11px DejaVu Sans, sans-serif"; g.textAlign = "left";
        // Round ticks, and both ends (each side of a two-sided scale has its own extreme).
        const yOf = (t) => top + ((s.hi - t) / (s.hi - s.lo)) * H;
        const ticks = niceTicks(s.lo, s.hi, false, 5).filter((t) => t >= s.lo && t <= s.hi && Math.abs(yOf(t) - top) > 12 && Math.abs(yOf(t) - top - H) > 12);
        if (s.kind === "diverging" && !ticks.includes(0)) ticks.push(0);
        for (const t of ticks) { g.fillRect(6 + bw, yOf(t), 4, 1); g.fillText(fmt(t), 12 + bw, yOf(t) + 4); }
        g.font = "bold 11px DejaVu Sans, sans-serif";
        g.fillRect(6 + bw, top, 6, 1); g.fillText(fmt(s.hi), 14 + bw, top + 4);
        g.fillRect(6 + bw, top + H - 1, 6, 1); g.fillText(fmt(s.lo), 14 + bw, top + H + 3);
        cv.dataset.lo = s.lo; cv.dataset.hi = s.hi;
        barDiv.appendChild(el("div", "barlabel", label));
        barDiv.appendChild(cv);
        const miss = el("div", "item"), sw = el("span", "sw");
        sw.style.background = "rgb(" + DATA.missing.join(",") + ")";
        miss.appendChild(sw); miss.appendChild(document.createTextNode("failed / no value"));
        barDiv.appendChild(miss);
      }
    }

    function legend() {
      legendDiv.innerHTML = "";
      const parts = [];
      if (curveKinds.size) {
        const kinds = [curveKinds.has("linear") ? "solid = linear (exact)" : "", curveKinds.has("nonlinear") ? "dashed = nonlinear" : ""].filter((x) => x);
        parts.push(mappedPair() ? "boundaries: " + kinds.join(", ") : "boundaries are drawn over the sweep's first two axes (choose them as x and y)");
      }
      if ((map.points || []).length) parts.push("measured points: filled = observed unstable, open = stable");
      if (axes.some((a) => a.name === "mu")) parts.push("dotted: μ = 0");
      parts.push("drag to pan, wheel to zoom, click a cell for its slices" + (map.panels.some((p) => p.source) ? " and its run" : ""));
      legendDiv.textContent = parts.join(" · ");
    }

    // --- a clicked cell: slices across the map, its values, its run ---
    function selectCell(pi, c, idx) {
      state.sel = { panel: pi, c, idx };
      drawAll();
      showSelection();
    }
    function sliceCanvas(pi, k, idx, title) {
      const panel = map.panels[pi];
      const q = map.quantities[state.q];
      // A class has no line: the slice shows Re(λ)max, where the boundary is its zero.
      const key = q.scale.kind === "categories" ? (panel.columns.some((c) => c.key === "linear_re") ? "linear_re" : null) : q.key;
      const col = key && panel.columns.find((c) => c.key === key);
      if (!col || !col.num) return null;
      const qq = map.quantities.find((x) => x.key === key) || q;
      const ax = axes[k], nk = ax.values.length;
      const xs = [], ys = [];
      for (let i = 0; i < nk; i++) { const j = idx.slice(); j[k] = i; xs.push(ax.values[i]); ys.push(col.num[j.reduce((s, x, m) => s + x * st[m], 0)]); }
      const W = 420, H = 200, m = { l: 64, r: 12, t: 22, b: 40 };
      const cv = el("canvas", "slice");
      cv.width = W; cv.height = H;
      const g = cv.getContext("2d");
      g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
      const fin = ys.filter(Number.isFinite);
      let y0 = fin.length ? Math.min(...fin) : 0, y1 = fin.length ? Math.max(...fin) : 1;
      if (key === "linear_re") { y0 = Math.min(y0, 0); y1 = Math.max(y1, 0); }
      if (!(y1 > y0)) { y0 -= 0.5; y1 += 0.5; }
      const pad = 0.06 * (y1 - y0); y0 -= pad; y1 += pad; // no trace on the frame
      const pw = W - m.l - m.r, ph = H - m.t - m.b;
      const X = (i) => m.l + ((i + 0.5) / nk) * pw, Y = (y) => m.t + ph - ((y - y0) / (y1 - y0)) * ph;
      g.strokeStyle = "#000"; g.strokeRect(m.l + 0.5, m.t + 0.5, pw - 1, ph - 1);
      g.font = "11px DejaVu Sans, sans-serif"; g.fillStyle = "#000"; g.textAlign = "right";
      for (const t of niceTicks(y0, y1, false, 4)) { if (t < y0 || t > y1) continue; g.fillRect(m.l - 4, Y(t), 4, 1); g.fillText(fmt(t), m.l - 6, Y(t) + 4); }
      g.textAlign = "center";
      for (const t of niceTicks(xs[0], xs[nk - 1], ax.log, 5)) { const x = m.l + ((findex(ax.values, t) + 0.5) / nk) * pw; if (x < m.l || x > m.l + pw) continue; g.fillRect(x, m.t + ph, 1, 4); g.fillText(fmt(t), x, m.t + ph + 15); }
      g.fillText(axisTitle(ax), m.l + pw / 2, H - 6);
      g.fillText(title, m.l + pw / 2, 14, W);
      if (y0 < 0 && y1 > 0) { g.strokeStyle = "#999"; g.setLineDash([2, 3]); g.beginPath(); g.moveTo(m.l, Y(0)); g.lineTo(m.l + pw, Y(0)); g.stroke(); g.setLineDash([]); }
      // Where the slice crosses zero (Re: the linear boundary), interpolated between cells.
      const crossings = [];
      if (key === "linear_re" || qq.scale.kind === "diverging") {
        for (let i = 0; i + 1 < nk; i++) {
          if (Number.isFinite(ys[i]) && Number.isFinite(ys[i + 1]) && (ys[i] > 0) !== (ys[i + 1] > 0)) {
            const f = ys[i] / (ys[i] - ys[i + 1]);
            crossings.push({ at: i + f, value: xs[i] + f * (xs[i + 1] - xs[i]) });
          }
        }
      }
      g.strokeStyle = "#b2182b"; g.setLineDash([5, 3]);
      for (const cr of crossings) { const x = m.l + ((cr.at + 0.5) / nk) * pw; g.beginPath(); g.moveTo(x, m.t); g.lineTo(x, m.t + ph); g.stroke(); }
      g.setLineDash([]);
      g.strokeStyle = "#2166ac"; g.lineWidth = 1.8; g.beginPath();
      let started = false;
      ys.forEach((y, i) => { if (!Number.isFinite(y)) { started = false; return; } if (started) g.lineTo(X(i), Y(y)); else g.moveTo(X(i), Y(y)); started = true; });
      g.stroke();
      if (nk <= 80) ys.forEach((y, i) => { if (Number.isFinite(y)) { g.beginPath(); g.arc(X(i), Y(y), 2.2, 0, 7); g.fillStyle = "#2166ac"; g.fill(); } });
      const si = idx[k];
      if (Number.isFinite(ys[si])) { g.beginPath(); g.arc(X(si), Y(ys[si]), 5, 0, 7); g.strokeStyle = "#000"; g.lineWidth = 2; g.stroke(); }
      const lab = el("div", "slicebox");
      lab.appendChild(cv);
      const note = el("div", "slicenote", (qq.label || key) + " along " + ax.symbol + (crossings.length ? "; crosses zero at " + ax.symbol + " = " + crossings.map((c) => fmt(c.value)).join(", ") : "; no zero crossing in this slice"));
      lab.appendChild(note);
      lab.dataset.crossings = crossings.map((c) => c.value).join(",");
      lab.dataset.axis = ax.name;
      return lab;
    }
    function showSelection() {
      sliceDiv.innerHTML = ""; cellDiv.innerHTML = "";
      const s = state.sel;
      if (!s) return;
      const panel = map.panels[s.panel];
      const head = el("pre", "cellhead", cellLines(s.panel, s.c, state.diff > 0 ? diffQuantity() : null).join("\n"));
      cellDiv.appendChild(head);
      cellDiv.dataset.cell = s.c; cellDiv.dataset.panel = s.panel;
      [state.xa, state.ya].filter((k) => k >= 0 && axes[k].values.length > 1).forEach((k) => {
        const fixed = axes.map((a, j) => j).filter((j) => j !== k).map((j) => axes[j].symbol + " = " + fmt(axes[j].values[s.idx[j]]) + unitText(axes[j].unit));
        const sl = sliceCanvas(s.panel, k, s.idx, "along " + axes[k].symbol + (fixed.length ? " at " + fixed.join(", ") : "") + " (cell " + s.c + ")");
        if (sl) sliceDiv.appendChild(sl);
      });
      const src = panel.source;
      if (!src) return;
      const sets = src.sets.concat(axes.map((a, k) => a.name + "=" + a.values[s.idx[k]]));
      const cmd = ["pantoscope", "simulate", "--preset", shq(src.preset)].concat(...sets.map((x) => ["--set", shq(x)]), ["--t", String(src.t_s), "--dt", String(src.dt_s), "--out", "cell-" + s.c]).join(" ");
      cellDiv.dataset.command = cmd;
      const cmdBox = el("div", "command");
      const input = el("input");
      input.readOnly = true; input.value = cmd; input.id = "command-" + mi; input.size = Math.min(120, cmd.length);
      const copy = el("button", "", "copy");
      copy.onclick = () => {
        input.select();
        if (navigator.clipboard && window.isSecureContext) navigator.clipboard.writeText(cmd); else document.execCommand("copy");
        copy.textContent = "copied";
      };
      cmdBox.appendChild(document.createTextNode("this cell alone: "));
      cmdBox.appendChild(input); cmdBox.appendChild(copy);
      cellDiv.appendChild(cmdBox);
      if (!SERVED) {
        cellDiv.appendChild(el("p", "hint", "To see this cell's modes and time history here, serve the folder: pantoscope serve " + shq(folderOfPage()) + ", then open the address it prints. Or run the command above."));
        return;
      }
      const status = el("p", "hint", "running cell " + s.c + " on the server …");
      cellDiv.appendChild(status);
      const asked = s.c;
      document.body.dataset.cellReady = "0";
      fetch("api/cell?panel=" + s.panel + "&cell=" + s.c)
        .then((r) => r.json().then((j) => ({ ok: r.ok, j })))
        .then(({ ok, j }) => {
          if (!state.sel || state.sel.c !== asked) return;
          if (!ok) { status.textContent = "the server refused: " + j.error; status.className = "error"; return; }
          status.remove();
          drawRun(j);
        })
        .catch((e) => { status.textContent = "no answer from the server: " + e; status.className = "error"; })
        .finally(() => { document.body.dataset.cellReady = "1"; });
    }

    function drawRun(r) {
      const o = r.outcome, h = r.history;
      const box = el("div", "run");
      box.id = "run-" + mi;
      Object.assign(box.dataset, {
        cell: r.cell, samples: h.samples, peakContactForceN: h.peak_contact_force_n,
        minContactForceN: h.min_contact_force_n, finalContactForceN: h.final_contact_force_n,
        finalTS: h.final_t_s, cls: o.class, contactLossFraction: o.contact_loss_fraction,
        frequencyHz: o.frequency_hz,
      });
      box.appendChild(el("p", "", "time history (" + r.t_s + " s at dt = " + r.dt_s + " s, CPU f64, " + h.samples + " samples): " +
        String(o.class).replace(/_/g, " ") + ", " + fmt(o.frequency_hz) + " Hz, envelope growth " + fmt(o.growth_rate_per_s) +
        " 1/s, contact loss " + fmt(100 * o.contact_loss_fraction) + " % of the last third, peak contact force " + fmt(h.peak_contact_force_n) + " N"));
      // Contact force: the min-max envelope of every sample; contact loss on its own strip.
      const W = 740, H = 260, m = { l: 86, r: 12, t: 12, b: 58 }, strip = 12;
      const cv = el("canvas", "history");
      cv.width = W; cv.height = H; cv.id = "history-" + mi;
      const g = cv.getContext("2d");
      g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
      const pw = W - m.l - m.r, ph = H - m.t - m.b;
      let f0 = Math.min(0, h.min_contact_force_n), f1 = h.peak_contact_force_n;
      if (!(f1 > f0)) f1 = f0 + 1;
      const pad = 0.05 * (f1 - f0); f0 -= pad; f1 += pad;
      const T = r.t_s;
      const X = (t) => m.l + (t / T) * pw, Y = (f) => m.t + ph - ((f - f0) / (f1 - f0)) * ph;
      g.strokeStyle = "#000"; g.strokeRect(m.l + 0.5, m.t + 0.5, pw - 1, ph - 1);
      g.fillStyle = "#2166ac";
      for (let i = 0; i < h.t_s.length; i++) {
        const x = X(h.t_s[i]), w = Math.max(1, X(i + 1 < h.t_s.length ? h.t_s[i + 1] : T) - x);
        const ya = Y(h.force_max_n[i]), yb = Y(h.force_min_n[i]);
        g.fillRect(x, ya, w, Math.max(1, yb - ya));
      }
      const sy = m.t + ph + 26;
      g.fillStyle = "#f0f0f0"; g.fillRect(m.l, sy, pw, strip);
      g.fillStyle = "#b2182b";
      for (let i = 0; i < h.t_s.length; i++) if (h.lost[i]) { const x = X(h.t_s[i]); g.fillRect(x, sy, Math.max(1, X(i + 1 < h.t_s.length ? h.t_s[i + 1] : T) - x), strip); }
      g.strokeStyle = "#000"; g.strokeRect(m.l + 0.5, sy + 0.5, pw - 1, strip);
      g.fillStyle = "#000"; g.font = "11px DejaVu Sans, sans-serif"; g.textAlign = "right";
      for (const t of niceTicks(f0, f1, false, 4)) { if (t < f0 || t > f1) continue; g.fillRect(m.l - 4, Y(t), 4, 1); g.fillText(fmt(t), m.l - 6, Y(t) + 4); }
      g.fillText("contact lost", m.l - 4, sy + 10);
      g.textAlign = "center";
      for (const t of niceTicks(0, T, false, 6)) { g.fillRect(X(t), m.t + ph, 1, 4); g.fillText(fmt(t), X(t), m.t + ph + 15); }
      g.fillText("t [s]", m.l + pw / 2, H - 6);
      g.save(); g.translate(12, m.t + ph / 2); g.rotate(-Math.PI / 2); g.fillText("contact force F_c [N]", 0, 0); g.restore();
      box.appendChild(cv);
      // Modes: every one, the least stable marked, and its shape.
      const t = el("table", "modes");
      t.innerHTML = "<tr><th>f [Hz]</th><th>ζ [-]</th><th>Re(λ) [1/s]</th><th>dominant DOF</th></tr>";
      for (const md of r.modes) {
        const tr = el("tr", md.least_stable ? "least" : "");
        [fmt(md.frequency_hz), fmt(md.damping_ratio), fmt(md.growth_rate_per_s), md.dominant_dof + (md.least_stable ? " (least stable)" : "")].forEach((x) => tr.appendChild(el("td", "", x)));
        t.appendChild(tr);
      }
      const modes = el("div", "modesbox");
      modes.appendChild(el("p", "", "modes at the static sliding state"));
      modes.appendChild(t);
      const shape = el("table", "modes shape");
      shape.innerHTML = "<tr><th>DOF</th><th>|φ|</th><th>phase [°]</th><th></th></tr>";
      for (const d of r.least_stable_shape) {
        const tr = el("tr");
        tr.appendChild(el("td", "", d.dof)); tr.appendChild(el("td", "", fmt(d.magnitude))); tr.appendChild(el("td", "", fmt(d.phase_deg)));
        const bar = el("td"), b = el("span", "shapebar");
        b.style.width = Math.round(120 * Math.min(1, d.magnitude)) + "px";
        bar.appendChild(b); tr.appendChild(bar);
        shape.appendChild(tr);
      }
      modes.appendChild(el("p", "", "least-stable mode's shape (largest entry 1)"));
      modes.appendChild(shape);
      box.appendChild(modes);
      cellDiv.appendChild(box);
    }

    // --- exports ---
    function viewPng() {
      const canv = Array.from(panelsDiv.querySelectorAll("canvas.map"));
      const bar = barDiv.querySelector("canvas");
      const all = bar ? canv.concat([bar]) : canv;
      const W = all.reduce((s, c) => s + c.width + 8, 0), H = Math.max(...all.map((c) => c.height)) + 24;
      const out = el("canvas");
      out.width = W; out.height = H;
      const g = out.getContext("2d");
      g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
      g.fillStyle = "#000"; g.font = "13px DejaVu Sans, sans-serif";
      const q = map.quantities[state.q];
      g.fillText(map.title + " — " + (state.diff > 0 ? "Δ " : "") + (q.label || q.key), 6, 16);
      let x = 0;
      for (const c of all) { g.drawImage(c, x, 24); x += c.width + 8; }
      const url = out.toDataURL("image/png");
      box.dataset.pngBytes = Math.round((url.length - 22) * 0.75);
      return url;
    }
    // Every cell inside the view of each drawn panel (and small multiple), all its columns.
    function viewCsv() {
      const v = state.view || fullView();
      const cols = map.panels[0].columns.filter((c) => c.label || c.key === "class_code");
      const head = ["panel", "cell"].concat(axes.map((a) => a.name), cols.map((c) => c.key));
      const lines = [head.map(csvField).join(",")];
      // A cell is in view when its centre is (a view spans at least one cell).
      const inView = (i, a0, a1) => i >= a0 - 1e-9 && i <= a1 + 1e-9;
      const xs = [], ys = [];
      for (let i = 0; i < n(state.xa); i++) if (inView(i, v.u0, v.u1)) xs.push(i);
      for (let i = 0; i < n(state.ya); i++) if (state.ya < 0 || inView(i, v.v0, v.v1)) ys.push(i);
      const idxs = [];
      const o = others();
      if (state.multiples && o.length) axes[o[0]].values.forEach((_, i) => { const j = state.idx.slice(); j[o[0]] = i; idxs.push(j); });
      else idxs.push(state.idx.slice());
      let count = 0;
      map.panels.forEach((p, pi) => {
        for (const idx of idxs) for (const ix of xs) for (const iy of ys) {
          const c = cellOf(ix, iy, idx);
          const ai = axes.map((a, k) => Math.floor(c / st[k]) % a.values.length);
          const row = [p.title || map.title, c].concat(ai.map((i, k) => axes[k].values[i]), cols.map((col) => { const cc = p.columns.find((x) => x.key === col.key); return cc ? colValue(cc, c) : ""; }));
          lines.push(row.map(csvField).join(","));
          count++;
        }
      });
      box.dataset.csvRows = count;
      return lines.join("\n") + "\n";
    }

    function drawAll() {
      panelsDiv.innerHTML = "";
      sliders.forEach((s) => {
        const o = others();
        s.l.style.display = state.multiples && s.k === o[0] ? "none" : "";
        s.out.textContent = " " + fmt(s.ax.values[state.idx[s.k]]) + unitText(s.ax.unit);
      });
      const o = others();
      const panels = state.diff > 0 ? [state.diff] : map.panels.map((_, i) => i);
      panels.forEach((pi) => {
        const panel = map.panels[pi];
        if (state.multiples && o.length) {
          axes[o[0]].values.forEach((val, i) => {
            const idx = state.idx.slice(); idx[o[0]] = i;
            panelsDiv.appendChild(drawPanel(pi, idx, true, (panel.title ? panel.title + ", " : "") + axes[o[0]].symbol + " = " + fmt(val) + unitText(axes[o[0]].unit)));
          });
        } else {
          panelsDiv.appendChild(drawPanel(pi, state.idx, panels.length > 2, panel.title));
        }
      });
      box.dataset.view = (() => { const v = state.view || fullView(); return [v.u0, v.u1, v.v0, v.v1].map((x) => x.toFixed(3)).join(","); })();
      drawBar();
      legend();
    }
    drawAll();
    const setDiff = (p) => { state.diff = p; if (diffSel) diffSel.value = p; drawAll(); };
    return { box, pickAxes, setDiff, select: (pi, c) => { const idx = axes.map((a, k) => Math.floor(c / st[k]) % a.values.length); selectCell(pi, c, idx); }, viewCsv, viewPng };
  }

  const root = document.getElementById("maps");
  const sets = root ? DATA.maps.map((m, i) => buildMapSet(m, i, root)) : [];
  // How long the page took to read its data and draw its maps (milliseconds).
  document.body.dataset.parseMs = Math.round(tParsed - t0);
  document.body.dataset.drawMs = Math.round(performance.now() - tParsed);

  // For tests, through real events on the canvas (CSS pixels of canvas P of map set M):
  // ?wheel=M,P,x,y,dy zooms, ?probe=M,P,x,y moves the mouse (hover), ?click=M,P,x,y clicks a
  // cell, ?export=M writes the view's CSV into #export-M and its PNG's size on the map set.
  // ?axes=M,X,Y maps axes X and Y; ?diff=M,P shows panel P minus panel 0.
  const args = new URLSearchParams(location.search);
  if (args.get("axes")) { const [m, x, y] = args.get("axes").split(",").map(Number); sets[m].pickAxes(x, y); }
  if (args.get("diff")) { const [m, p] = args.get("diff").split(",").map(Number); sets[m].setDiff(p); }
  const canvasOf = (m, p) => document.querySelectorAll(".mapset")[m].querySelectorAll("canvas.map")[p];
  const at = (cv, x, y) => { const r = cv.getBoundingClientRect(); return { clientX: r.left + x, clientY: r.top + y, bubbles: true, cancelable: true }; };
  if (args.get("wheel")) {
    const [m, p, x, y, dy] = args.get("wheel").split(",").map(Number);
    const cv = canvasOf(m, p);
    cv.dispatchEvent(new WheelEvent("wheel", Object.assign(at(cv, x, y), { deltaY: dy })));
  }
  if (args.get("probe")) {
    const [m, p, x, y] = args.get("probe").split(",").map(Number);
    const cv = canvasOf(m, p);
    cv.dispatchEvent(new MouseEvent("mousemove", at(cv, x, y)));
  }
  if (args.get("click")) {
    const [m, p, x, y] = args.get("click").split(",").map(Number);
    const cv = canvasOf(m, p);
    cv.dispatchEvent(new MouseEvent("mousedown", at(cv, x, y)));
    cv.dispatchEvent(new MouseEvent("mouseup", at(cv, x, y)));
    cv.dispatchEvent(new MouseEvent("click", at(cv, x, y)));
  }
  if (args.get("export")) {
    const m = Number(args.get("export"));
    const pre = el("pre");
    pre.id = "export-" + m; pre.hidden = true;
    pre.textContent = sets[m].viewCsv();
    sets[m].viewPng();
    document.body.appendChild(pre);
  }
  document.querySelectorAll("canvas.map").forEach((cv) => {
    const r = cv.getBoundingClientRect();
    cv.dataset.page = [Math.round(r.left + scrollX), Math.round(r.top + scrollY)].join(",");
  });
  window.addEventListener("load", () => {
    document.body.dataset.resources = performance.getEntriesByType("resource").map((e) => e.name).join(" ");
    document.body.dataset.blocked = window.__blocked.join(" ");
    const imgs = Array.from(document.images);
    document.body.dataset.images = imgs.filter((i) => i.complete && i.naturalWidth > 0).length + "/" + imgs.length;
    // Nothing wider than the window: text wraps, tables and wide maps scroll in their boxes.
    document.body.dataset.overflowX = document.documentElement.scrollWidth > document.documentElement.clientWidth ? "1" : "0";
    document.body.dataset.ready = "1";
  });
})();
