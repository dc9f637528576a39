// pantoscope output viewer: interactive heatmaps drawn on canvases from the embedded cell data.
// Plain JavaScript, no libraries, nothing loaded from anywhere.
"use strict";
(function () {
  const t0 = performance.now();
  const DATA = JSON.parse(document.getElementById("data").textContent);
  const tParsed = performance.now();
  const hover = document.getElementById("hover");
  const PW = 480, PH = 360, SW = 300, SH = 225; // plot sizes: single panel, small multiple
  const M = { l: 72, r: 12, t: 26, b: 44 };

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
  function fmt(v) {
    if (v === null || v === undefined || !Number.isFinite(v)) return "–";
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return Number(v.toPrecision(4)).toExponential();
    return String(Number(v.toPrecision(4)));
  }
  function colValue(col, c) {
    if (col.num) return col.num[c];
    return col.strings[col.codes[c]];
  }
  // Fractional index of value v along an axis (its values in order): the cell grid is drawn in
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

  // Round tick values inside an axis' range: 1-2-5 steps, or decades on a log axis.
  function niceTicks(ax, n) {
    const v = ax.values, lo = Math.min(v[0], v[v.length - 1]), hi = Math.max(v[0], v[v.length - 1]);
    if (!(hi > lo)) return [v[0]];
    if (ax.log && lo > 0) {
      const t = [];
      const d0 = Math.floor(Math.log10(lo)), d1 = Math.ceil(Math.log10(hi));
      const ms = d1 - d0 > 3 ? [1] : [1, 2, 5];
      for (let d = d0; d <= d1; d++) for (const m of ms) { const x = m * Math.pow(10, d); if (x >= lo * (1 - 1e-9) && x <= hi * (1 + 1e-9)) t.push(x); }
      return t;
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

  function buildMapSet(map, mi, root) {
    const box = document.createElement("div");
    box.className = "mapset";
    box.innerHTML = "<h3></h3><div class=controls></div><div class=panels></div><div class=legend></div>";
    box.querySelector("h3").textContent = map.title;
    root.appendChild(box);
    const controls = box.querySelector(".controls"), panelsDiv = box.querySelector(".panels");
    const legendDiv = box.querySelector(".legend");
    const axes = map.axes, st = strides(axes);
    const state = { q: 0, extra: axes.slice(2).map(() => 0), multiples: axes.length > 2 && axes[2].values.length <= 16 };
    const sel = document.createElement("select");
    sel.id = "quantity-" + mi;
    map.quantities.forEach((q, i) => {
      const o = document.createElement("option");
      o.value = i;
      o.textContent = q.scale.label || q.key;
      sel.appendChild(o);
    });
    const lab = document.createElement("label");
    lab.textContent = "quantity ";
    lab.appendChild(sel);
    controls.appendChild(lab);
    sel.onchange = () => { state.q = Number(sel.value); draw(); };
    if (axes.length > 2) {
      const cb = document.createElement("input");
      cb.type = "checkbox";
      cb.checked = state.multiples;
      const l = document.createElement("label");
      l.appendChild(cb);
      l.appendChild(document.createTextNode(" small multiples over " + axes[2].name));
      controls.appendChild(l);
      cb.onchange = () => { state.multiples = cb.checked; draw(); };
    }
    const sliders = [];
    axes.slice(2).forEach((ax, k) => {
      const l = document.createElement("label");
      const r = document.createElement("input");
      r.type = "range"; r.min = 0; r.max = ax.values.length - 1; r.value = 0; r.id = "slider-" + mi + "-" + k;
      const out = document.createElement("span");
      l.appendChild(document.createTextNode(ax.name + " "));
      l.appendChild(r);
      l.appendChild(out);
      controls.appendChild(l);
      r.oninput = () => { state.extra[k] = Number(r.value); draw(); };
      sliders.push({ l, r, out, ax, k });
    });

    function sliceIndex(extra) {
      let s = 0;
      extra.forEach((i, k) => { s = s * axes[2 + k].values.length + i; });
      return s;
    }

    function drawPanel(panel, pi, extra, small, title) {
      const q = map.quantities[state.q];
      const col = panel.columns.find((c) => c.key === q.key);
      const nx = axes[0].values.length, ny = axes.length > 1 ? axes[1].values.length : 1;
      const pw = small ? SW : PW, ph = small ? SH : PH;
      const cv = document.createElement("canvas");
      cv.width = M.l + pw + M.r; cv.height = M.t + ph + M.b;
      cv.dataset.plot = [M.l, M.t, pw, ph].join(",");
      cv.dataset.nx = nx; cv.dataset.ny = ny; cv.dataset.panel = pi;
      cv.dataset.extra = extra.join(",");
      cv.className = "map";
      const g = cv.getContext("2d");
      g.fillStyle = "#fff"; g.fillRect(0, 0, cv.width, cv.height);
      let base = 0;
      extra.forEach((i, k) => { base += i * st[2 + k]; });
      const img = g.createImageData(nx, ny);
      for (let iy = 0; iy < ny; iy++) {
        for (let ix = 0; ix < nx; ix++) {
          const c = base + ix * st[0] + (axes.length > 1 ? iy * st[1] : 0);
          const rgb = colorOf(q.scale, col ? col.num[c] : null);
          const o = 4 * ((ny - 1 - iy) * nx + ix);
          img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
        }
      }
      const tmp = document.createElement("canvas");
      tmp.width = nx; tmp.height = ny;
      tmp.getContext("2d").putImageData(img, 0, 0);
      g.imageSmoothingEnabled = false;
      g.drawImage(tmp, M.l, M.t, pw, ph);
      g.strokeStyle = "#000"; g.lineWidth = 1; g.strokeRect(M.l + 0.5, M.t + 0.5, pw - 1, ph - 1);
      // Boundaries of this slice.
      const px = (x) => M.l + ((findex(axes[0].values, x) + 0.5) * pw) / nx;
      const py = (y) => M.t + ph - ((findex(axes[1].values, y) + 0.5) * ph) / ny;
      const slice = sliceIndex(extra);
      for (const cu of panel.curves) {
        if (cu.slice !== slice || cu.points.length === 0) continue;
        g.save();
        g.beginPath();
        g.rect(M.l, M.t, pw, ph);
        g.clip();
        const path = () => {
          g.beginPath();
          cu.points.forEach((p, i) => (i ? g.lineTo(px(p[0]), py(p[1])) : g.moveTo(px(p[0]), py(p[1]))));
        };
        if (cu.kind === "nonlinear") {
          path(); g.setLineDash([]); g.strokeStyle = "#fff"; g.lineWidth = 3; g.stroke();
          path(); g.setLineDash([7, 5]); g.strokeStyle = "#000"; g.lineWidth = 2; g.stroke();
        } else {
          path(); g.setLineDash([]); g.strokeStyle = "#000"; g.lineWidth = 2.5; g.stroke();
        }
        g.restore();
      }
      // Axes: ticks at about five cell centres, labels with units.
      g.fillStyle = "#000"; g.font = "11px DejaVu Sans, sans-serif"; g.textAlign = "center";
      for (const v of niceTicks(axes[0], small ? 4 : 6)) {
        const x = px(v);
        g.fillRect(x, M.t + ph, 1, 4);
        g.fillText(fmt(v), x, M.t + ph + 15);
      }
      g.fillText(axes[0].name + " [" + axes[0].unit + "]", M.l + pw / 2, M.t + ph + 34);
      if (axes.length > 1) {
        g.textAlign = "right";
        for (const v of niceTicks(axes[1], small ? 4 : 6)) {
          const y = py(v);
          g.fillRect(M.l - 4, y, 4, 1);
          g.fillText(fmt(v), M.l - 6, y + 4);
        }
        g.save(); g.translate(12, M.t + ph / 2); g.rotate(-Math.PI / 2); g.textAlign = "center";
        g.fillText(axes[1].name + " [" + axes[1].unit + "]", 0, 0); g.restore();
      }
      g.textAlign = "center"; g.font = "13px DejaVu Sans, sans-serif";
      g.fillText(title, M.l + pw / 2, 17, pw + M.l);
      cv.addEventListener("mousemove", (ev) => showCell(ev, cv, panel, extra));
      cv.addEventListener("mouseleave", () => { hover.style.display = "none"; });
      return cv;
    }

    function showCell(ev, cv, panel, extra) {
      const r = cv.getBoundingClientRect();
      const [l, t, pw, ph] = cv.dataset.plot.split(",").map(Number);
      const nx = Number(cv.dataset.nx), ny = Number(cv.dataset.ny);
      const x = ev.clientX - r.left - l, y = ev.clientY - r.top - t;
      if (x < 0 || y < 0 || x >= pw || y >= ph) { hover.style.display = "none"; return; }
      const ix = Math.floor((x * nx) / pw), iy = ny - 1 - Math.floor((y * ny) / ph);
      let c = ix * st[0] + (axes.length > 1 ? iy * st[1] : 0);
      extra.forEach((i, k) => { c += i * st[2 + k]; });
      const lines = [panel.title ? panel.title : map.title, "cell " + c];
      const idx = [ix, iy].concat(extra);
      axes.forEach((a, k) => lines.push(a.name + " = " + fmt(a.values[idx[k]]) + " " + a.unit));
      for (const col of panel.columns) {
        const v = colValue(col, c);
        if (col.num) lines.push(col.label + ": " + fmt(v));
        else if (v) lines.push(col.label + ": " + v);
      }
      hover.textContent = lines.join("\n");
      hover.dataset.cell = c;
      hover.style.display = "block";
      hover.style.left = ev.clientX + 14 + "px";
      hover.style.top = ev.clientY + 10 + "px";
    }

    function legend() {
      const s = map.quantities[state.q].scale;
      legendDiv.innerHTML = "";
      const head = document.createElement("div");
      head.textContent = (s.label || map.quantities[state.q].key) + ":";
      legendDiv.appendChild(head);
      const item = (rgb, text) => {
        const d = document.createElement("div");
        const sw = document.createElement("span");
        sw.className = "sw"; sw.style.background = "rgb(" + rgb.join(",") + ")";
        d.appendChild(sw); d.appendChild(document.createTextNode(text));
        legendDiv.appendChild(d);
      };
      if (s.kind === "categories") s.names.forEach((n, i) => item(s.colors[i], n));
      else {
        const ticks = [0, 1, 2, 3, 4].map((k) => s.lo + ((s.hi - s.lo) * k) / 4);
        // A diverging scale's white point, zero, is always among the entries.
        if (s.kind === "diverging" && !ticks.includes(0)) { ticks.push(0); ticks.sort((a, b) => a - b); }
        for (const v of ticks) item(colorOf(s, v), fmt(v));
      }
      item(DATA.missing, "failed / non-finite");
      const b = document.createElement("div");
      b.textContent = "boundaries: solid = linear (exact), dashed = nonlinear";
      legendDiv.appendChild(b);
    }

    function draw() {
      panelsDiv.innerHTML = "";
      sliders.forEach((s) => {
        const hidden = s.k === 0 && state.multiples;
        s.l.style.display = hidden ? "none" : "";
        s.out.textContent = " " + fmt(s.ax.values[state.extra[s.k]]) + " " + s.ax.unit;
      });
      map.panels.forEach((panel, pi) => {
        if (state.multiples) {
          axes[2].values.forEach((v, i) => {
            const extra = state.extra.slice(); extra[0] = i;
            panelsDiv.appendChild(drawPanel(panel, pi, extra, true, (panel.title ? panel.title + ", " : "") + axes[2].name + " = " + fmt(v)));
          });
        } else {
          panelsDiv.appendChild(drawPanel(panel, pi, state.extra, map.panels.length > 2, panel.title));
        }
      });
      legend();
    }
    draw();
  }

  const root = document.getElementById("maps");
  if (root) DATA.maps.forEach((m, i) => buildMapSet(m, i, root));
  // How long the page took to read its data and draw its maps (milliseconds).
  document.body.dataset.parseMs = Math.round(tParsed - t0);
  document.body.dataset.drawMs = Math.round(performance.now() - tParsed);

  // For tests: ?probe=M,P,x,y moves the mouse to (x, y) of canvas P of map set M (CSS pixels of
  // the canvas) through a real mousemove event; the resources the page loaded are recorded.
  const probe = new URLSearchParams(location.search).get("probe");
  if (probe) {
    const [m, p, x, y] = probe.split(",").map(Number);
    const cv = document.querySelectorAll(".mapset")[m].querySelectorAll("canvas.map")[p];
    const r = cv.getBoundingClientRect();
    cv.dispatchEvent(new MouseEvent("mousemove", { clientX: r.left + x, clientY: r.top + y, bubbles: true }));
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
    document.body.dataset.ready = "1";
  });
})();
