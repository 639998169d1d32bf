// coop-pin HTML playback: the run in 3D (meshcat's three.js) beside its plots, in time.
// Reads the JSON of <script id="coop-pin-data">; fetches nothing. Page fragment options:
// #t=2.5 (paused at 2.5 s), #ghosts=0 (desired ghosts hidden).
"use strict";
(function () {
  const STARTED = performance.now();  // the clock runs from here: decoding takes no run time
  const THREE = MeshCat.THREE;
  const DATA = JSON.parse(document.getElementById("coop-pin-data").textContent);
  const TYPES = { uint8: Uint8Array, int8: Int8Array, uint16: Uint16Array, int16: Int16Array,
                  uint32: Uint32Array, int32: Int32Array, float32: Float32Array,
                  float64: Float64Array };
  const SVG = "http://www.w3.org/2000/svg";

  async function decode(array) {  // {dtype, shape, data}: base64 of deflated little-endian bytes
    const bytes = Uint8Array.from(atob(array.data), (c) => c.charCodeAt(0));
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new TYPES[array.dtype](await new Response(stream).arrayBuffer());
  }

  async function decodeAll(node) {  // every encoded array of the data, in place
    if (Array.isArray(node)) { for (const x of node) await decodeAll(x); return; }
    if (node === null || typeof node !== "object") return;
    for (const key of Object.keys(node)) {
      const v = node[key];
      if (v && typeof v === "object" && typeof v.data === "string" && v.dtype) {
        node[key] = await decode(v);
      } else { await decodeAll(v); }
    }
  }

  function geometryOf(part) {  // positions quantized over [low, low + span]; normals computed
    const q = part.position, p = new Float32Array(q.length);
    for (let i = 0; i < q.length; i++) p[i] = part.low[i % 3] + part.span[i % 3] * q[i] / 65535;
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(p, 3));
    g.setIndex(new THREE.BufferAttribute(part.index, 1));
    g.computeVertexNormals();
    return g;
  }

  function material(rgba, opacity) {  // translucent ones lose where they meet an opaque surface
    const m = new THREE.MeshLambertMaterial({ color: new THREE.Color(rgba[0], rgba[1], rgba[2]) });
    const alpha = opacity === undefined ? rgba[3] : opacity;
    if (alpha < 1) {
      m.transparent = true; m.opacity = alpha; m.depthWrite = false;
      m.polygonOffset = true; m.polygonOffsetFactor = 2; m.polygonOffsetUnits = 2;
    }
    return m;
  }

  function rgbaOf(hex, alpha) {
    const c = new THREE.Color(hex);
    return [c.r, c.g, c.b, alpha];
  }

  function buildInstances(root, geometries, ghost) {  // one group per geometry object
    const groups = [];
    for (const inst of DATA.instances) {
      const group = new THREE.Group();
      DATA.meshes[inst.mesh].parts.forEach((part, j) => {
        let rgba = inst.override ? inst.color : part.color || inst.color;
        let opacity;
        if (ghost) {
          rgba = inst.robot < 0 ? DATA.object_ghost_color : rgbaOf(DATA.robots[inst.robot].color, 1);
          opacity = inst.robot < 0 ? DATA.object_ghost_color[3] : DATA.ghost_opacity;
        }
        group.add(new THREE.Mesh(geometries[inst.mesh][j], material(rgba, opacity)));
      });
      root.add(group);
      groups.push(group);
    }
    return groups;
  }

  function arrow(hex, radius, opacity) {  // a unit shaft along y and a head, placed per frame
    const m = material(rgbaOf(hex, 1), opacity);
    const shaft = new THREE.Mesh(new THREE.CylinderGeometry(radius, radius, 1, 16), m);
    const head = new THREE.Mesh(new THREE.CylinderGeometry(0, 2.5 * radius, 0.06, 16), m);
    return { shaft, head };
  }

  function placeArrow(a, point, force) {
    const norm = Math.hypot(force[0], force[1], force[2]);
    const length = Math.max(DATA.arrow_scale * norm, 1e-6);
    const dir = norm > 1e-12 ? new THREE.Vector3(force[0], force[1], force[2]).divideScalar(norm)
      : new THREE.Vector3(0, 1, 0);
    const turn = new THREE.Quaternion().setFromUnitVectors(new THREE.Vector3(0, 1, 0), dir);
    const p = new THREE.Vector3(point[0], point[1], point[2]);
    a.shaft.quaternion.copy(turn); a.head.quaternion.copy(turn);
    a.shaft.scale.set(1, length, 1);
    a.shaft.position.copy(p).addScaledVector(dir, 0.5 * length);
    a.head.position.copy(p).addScaledVector(dir, length + 0.03);
  }

  // ---- plots (SVG): one panel per DATA.panels entry, a cursor each ----
  const plot = { width: 0, height: 0, left: 46, right: 8, top: 18, bottom: 18, cursors: [] };

  function xOf(t) {
    const t0 = DATA.times[0], t1 = DATA.times[DATA.times.length - 1];
    return plot.left + (plot.width - plot.left - plot.right) * (t - t0) / Math.max(t1 - t0, 1e-9);
  }

  function tOf(x) {
    const t0 = DATA.times[0], t1 = DATA.times[DATA.times.length - 1];
    const u = (x - plot.left) / (plot.width - plot.left - plot.right);
    return Math.min(t1, Math.max(t0, t0 + u * (t1 - t0)));
  }

  function el(name, attrs, parent) {
    const e = document.createElementNS(SVG, name);
    for (const k of Object.keys(attrs)) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }

  function drawPanel(panel, box) {
    const svg = el("svg", { class: "panel", width: plot.width, height: plot.height }, box);
    let low = Infinity, high = -Infinity;
    for (const s of panel.series) for (const v of s.values) { low = Math.min(low, v); high = Math.max(high, v); }
    if (!(high > low)) { low -= 1; high += 1; }
    const pad = 0.08 * (high - low); low -= pad; high += pad;
    const yOf = (v) => plot.top + (plot.height - plot.top - plot.bottom) * (high - v) / (high - low);
    el("rect", { x: plot.left, y: plot.top, width: plot.width - plot.left - plot.right,
                 height: plot.height - plot.top - plot.bottom, class: "frame" }, svg);
    const ticks = [low + pad, 0.5 * (low + high), high - pad];
    for (const v of ticks) {
      el("line", { x1: plot.left, x2: plot.width - plot.right, y1: yOf(v), y2: yOf(v), class: "grid" }, svg);
      el("text", { x: plot.left - 3, y: yOf(v) + 3, class: "tick", "text-anchor": "end" }, svg)
        .textContent = Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(2);
    }
    for (let t = Math.ceil(DATA.times[0]); t <= DATA.times[DATA.times.length - 1]; t += 1) {
      el("text", { x: xOf(t), y: plot.height - 4, class: "tick", "text-anchor": "middle" }, svg)
        .textContent = t + (t === 0 ? " s" : "");
    }
    el("text", { x: plot.left, y: 12, class: "title" }, svg).textContent = panel.title;
    let legendX = plot.width - plot.right;
    for (const s of panel.series.slice().reverse()) {
      const label = el("text", { x: legendX, y: 12, class: "legend", "text-anchor": "end",
                                 fill: s.color }, svg);
      label.textContent = s.label;
      legendX -= 7 * s.label.length + 8;
    }
    for (const s of panel.series) {
      let d = "";
      s.values.forEach((v, i) => { d += (i ? "L" : "M") + xOf(DATA.times[i]).toFixed(1) + "," + yOf(v).toFixed(1); });
      el("path", { d, class: "series", stroke: s.color, "data-label": s.label,
                   "stroke-dasharray": s.dashed ? "5,3" : "none" }, svg);
    }
    plot.cursors.push(el("line", { class: "cursor", y1: plot.top, y2: plot.height - plot.bottom,
                                   x1: plot.left, x2: plot.left }, svg));
    const seekAt = (e) => { const r = svg.getBoundingClientRect(); clock.seek(tOf(e.clientX - r.left)); };
    svg.addEventListener("pointerdown", (e) => { svg.setPointerCapture(e.pointerId); seekAt(e); });
    svg.addEventListener("pointermove", (e) => { if (e.buttons & 1) seekAt(e); });
  }

  function drawPlots() {
    const box = document.getElementById("plots");
    box.innerHTML = ""; plot.cursors = [];
    plot.width = box.clientWidth;
    plot.height = Math.max(110, Math.floor(box.clientHeight / DATA.panels.length) - 4);
    for (const panel of DATA.panels) drawPanel(panel, box);
  }

  // ---- the clock: plays in a loop at 1x, or holds a time ----
  const clock = {
    start: null, offset: 0, paused: false,
    now() {
      if (this.paused || this.start === null) return this.offset;
      const t0 = DATA.times[0], span = DATA.times[DATA.times.length - 1] - t0;
      const t = this.offset + (performance.now() - this.start) / 1000;
      return span > 0 ? t0 + ((t - t0) % span) : t0;
    },
    seek(t) { this.offset = t; this.start = performance.now(); },
    toggle() { this.offset = this.now(); this.start = performance.now(); this.paused = !this.paused; },
  };

  function frameAt(t) {  // the last frame at or before t
    let lo = 0, hi = DATA.times.length - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (DATA.times[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }

  function placeAll(groups, placements, k) {
    const n = groups.length, base = 7 * n * k;
    for (let i = 0; i < n; i++) {
      const o = base + 7 * i;
      groups[i].position.set(placements[o], placements[o + 1], placements[o + 2]);
      groups[i].quaternion.set(placements[o + 3], placements[o + 4], placements[o + 5], placements[o + 6]);
    }
  }

  function readout(t, k) {
    let text = "t = " + t.toFixed(2) + " s";
    for (const r of DATA.readout) text += "   " + r.label + " = " + r.values[k].toPrecision(3) + " " + r.unit;
    document.getElementById("readout").textContent = text;
  }

  async function main() {
    await decodeAll(DATA);
    clock.offset = DATA.times[0];
    const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
    window.viewer = viewer;
    viewer.set_property(["Axes"], "visible", false);
    viewer.set_property(["Cameras", "default", "rotated", "<object>"], "position", DATA.camera);
    viewer.set_transform(["coop_pin"], DATA.root);
    const root = viewer.scene_tree.find(["coop_pin"]).object;
    const geometries = DATA.meshes.map((m) => m.parts.map(geometryOf));
    const actual = buildInstances(root, geometries, false);
    const ghostRoot = new THREE.Group();
    root.add(ghostRoot);
    const ghosts = buildInstances(ghostRoot, geometries, true);
    DATA.instances.forEach((inst, i) => { if (inst.robot >= 0 && !DATA.robot_ghosts) ghosts[i].visible = false; });
    const arrows = DATA.robots.map((r) => ({
      measured: arrow(r.color, 0.012, 1), desired: arrow(r.color, 0.024, DATA.desired_arrow_opacity) }));
    for (const a of arrows) for (const part of [a.measured, a.desired]) { root.add(part.shaft); root.add(part.head); }
    const nr = DATA.robots.length;
    const toggle = document.getElementById("ghosts");
    const options = new URLSearchParams(location.hash.slice(1));
    if (options.get("ghosts") === "0") toggle.checked = false;
    if (options.has("t")) { clock.paused = true; clock.offset = parseFloat(options.get("t")); }
    const button = document.getElementById("play");
    button.textContent = clock.paused ? "play" : "pause";
    button.onclick = () => { clock.toggle(); button.textContent = clock.paused ? "play" : "pause"; };
    const moveCursors = (t) => {
      const x = xOf(t).toFixed(1);
      for (const c of plot.cursors) { c.setAttribute("x1", x); c.setAttribute("x2", x); c.setAttribute("data-t", t.toFixed(3)); }
    };
    drawPlots();
    window.addEventListener("resize", () => { drawPlots(); moveCursors(clock.now()); });
    let shown = -1, shownGhosts = null, shownT = null;
    function update() {
      requestAnimationFrame(update);
      if (clock.start === null) clock.start = STARTED;
      const t = clock.now(), k = frameAt(t);
      ghostRoot.visible = toggle.checked;
      if (k !== shown || shownGhosts !== toggle.checked) {
        placeAll(actual, DATA.placements, k);
        placeAll(ghosts, DATA.placements_d, k);
        for (let i = 0; i < nr; i++) {
          const o = 3 * (nr * k + i), point = DATA.grasp_points.subarray(o, o + 3);
          placeArrow(arrows[i].measured, point, DATA.forces.subarray(o, o + 3));
          placeArrow(arrows[i].desired, point, DATA.forces_d.subarray(o, o + 3));
        }
        shown = k; shownGhosts = toggle.checked;
        viewer.set_dirty();
      }
      if (t !== shownT) {
        moveCursors(t);
        readout(t, k);
        shownT = t;
      }
    }
    update();
    document.body.setAttribute("data-ready", "1");
  }

  main().catch((e) => {
    document.getElementById("readout").textContent = "the playback could not start: " + e;
    throw e;
  });
})();
