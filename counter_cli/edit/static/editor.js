// counter edit: the page. Plain canvas and hand-written JavaScript, written for this project.
//
// The server is the authority for every rule: road edits are checked and applied by the same
// library code as `counter roads edit`, targets by `counter targets place`'s rules. The page
// keeps the user's work (the list of road edits and the targets) and an undo history of
// snapshots of it. World coordinates are ENU metres (x east, y north); headings are compass
// degrees, clockwise from north.
"use strict";

(() => {
  const TOKEN = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const canvas = $("plan");
  const ctx = canvas.getContext("2d");
  const hitCtx = document.createElement("canvas").getContext("2d"); // identity transform
  const DRAG_PX = 4; // movement below this is a click
  const HANDLE_PX = 30; // distance of the heading handle from a target's centre
  const TYPE_COLOURS = ["#d62728", "#1f77b4", "#9467bd", "#7f7f7f", "#ff7f0e", "#2ca02c",
    "#8c564b", "#e377c2"];

  const S = {
    scene: null,
    roads: [], // [{id, name, class, polygons}]
    roadOf: new Map(), // piece id -> road
    edits: [],
    targets: [], // [{type, x, y, heading_deg, road: null | {id, along_m, against}, id?}]
    savedTargets: "[]",
    history: [],
    hpos: -1,
    mode: "roads",
    selection: [], // piece ids in the order selected
    selTarget: -1,
    view: { cx: 0, cy: 0, scale: 1 }, // world centre (m), pixels per metre
    drag: null,
    hover: null,
    wind: null, // {layer, image}
    busy: false,
  };
  let items = { buildings: [], ground: [] }; // {id, path: Path2D, bbox, ...}
  let grid = null;
  let needsDraw = true;

  // ---- talking to the server -------------------------------------------------------------

  async function api(method, path, body) {
    const opts = { method, headers: { "X-Counter-Token": TOKEN } };
    if (body !== undefined) {
      opts.headers["Content-Type"] = "application/json";
      opts.body = JSON.stringify(body);
    }
    const res = await fetch(path, opts);
    let data = null;
    try { data = await res.json(); } catch (e) { data = { error: `HTTP ${res.status}` }; }
    if (!res.ok) throw new Error(data && data.error ? data.error : `HTTP ${res.status}`);
    return data;
  }

  function say(text, kind) {
    const m = $("message");
    m.textContent = text;
    m.className = kind || "";
  }

  // ---- geometry --------------------------------------------------------------------------

  function buildPath(rings) {
    const p = new Path2D();
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const poly of rings) {
      for (const ring of poly) {
        ring.forEach(([x, y], i) => {
          if (i === 0) p.moveTo(x, y); else p.lineTo(x, y);
          if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y;
        });
        p.closePath();
      }
    }
    return { path: p, bbox: [x0, y0, x1, y1] };
  }

  // A uniform grid of bounding boxes for hit tests and box selection.
  function buildGrid(all, bounds) {
    const [xmin, ymin, xmax, ymax] = bounds;
    const cell = Math.max((xmax - xmin), (ymax - ymin)) / 64 || 1;
    const nx = Math.ceil((xmax - xmin) / cell) + 1, ny = Math.ceil((ymax - ymin) / cell) + 1;
    const cells = new Map();
    const key = (i, j) => i * 100003 + j;
    const ij = (x, y) => [Math.floor((x - xmin) / cell), Math.floor((y - ymin) / cell)];
    for (const it of all) {
      const [a, b] = ij(it.bbox[0], it.bbox[1]), [c, d] = ij(it.bbox[2], it.bbox[3]);
      for (let i = a; i <= c; i++) for (let j = b; j <= d; j++) {
        const k = key(i, j);
        if (!cells.has(k)) cells.set(k, []);
        cells.get(k).push(it);
      }
    }
    return {
      near(x, y) { const [i, j] = ij(x, y); return cells.get(key(i, j)) || []; },
      box(x0, y0, x1, y1) {
        const out = new Set();
        const [a, b] = ij(x0, y0), [c, d] = ij(x1, y1);
        for (let i = a; i <= c; i++) for (let j = b; j <= d; j++)
          for (const it of cells.get(key(i, j)) || []) out.add(it);
        return [...out];
      },
      nx, ny,
    };
  }

  const toScreen = (x, y) => {
    const v = S.view;
    return [(x - v.cx) * v.scale + canvas.clientWidth / 2, (v.cy - y) * v.scale + canvas.clientHeight / 2];
  };
  const toWorld = (sx, sy) => {
    const v = S.view;
    return [(sx - canvas.clientWidth / 2) / v.scale + v.cx, v.cy - (sy - canvas.clientHeight / 2) / v.scale];
  };

  function fitView() {
    const [xmin, ymin, xmax, ymax] = S.scene.bounds_m;
    S.view.cx = (xmin + xmax) / 2;
    S.view.cy = (ymin + ymax) / 2;
    S.view.scale = 0.95 * Math.min(canvas.clientWidth / (xmax - xmin || 1),
      canvas.clientHeight / (ymax - ymin || 1));
  }

  // ---- colours ---------------------------------------------------------------------------

  function hue(text) { // a stable hue per road id
    let h = 2166136261;
    for (let i = 0; i < text.length; i++) { h ^= text.charCodeAt(i); h = Math.imul(h, 16777619); }
    return ((h >>> 0) % 360);
  }
  function roadColour(road) {
    if (!road) return "#c8c2b4";
    const h = hue(road.id);
    return road.class === "parking" ? `hsl(${h} 35% 72%)` : `hsl(${h} 62% 58%)`;
  }
  let maxHeight = 1;
  function buildingColour(h) { // low: light, tall: dark
    const t = Math.min(1, Math.max(0, h / maxHeight));
    const l = 78 - 50 * t;
    return `hsl(215 12% ${l}%)`;
  }
  function windColour(t) { // blue -> green -> yellow, t in [0, 1]
    const stops = [[49, 54, 149], [69, 117, 180], [116, 196, 118], [254, 224, 139], [244, 109, 67]];
    const f = Math.min(0.9999, Math.max(0, t)) * (stops.length - 1);
    const i = Math.floor(f), u = f - i;
    return stops[i].map((c, k) => Math.round(c + (stops[i + 1][k] - c) * u));
  }
  function typeIndex(name) { return Math.max(0, S.scene.types.findIndex((t) => t.name === name)); }
  function typeOf(name) { return S.scene.types[typeIndex(name)]; }

  // ---- drawing ---------------------------------------------------------------------------

  function draw() {
    needsDraw = false;
    const t0 = performance.now();
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    const v = S.view, s = v.scale;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#f4f1ea";
    ctx.fillRect(0, 0, w, h);
    // World transform: x east to the right, y north up.
    ctx.setTransform(dpr * s, 0, 0, -dpr * s, dpr * (w / 2 - v.cx * s), dpr * (h / 2 + v.cy * s));
    const px = 1 / s; // one screen pixel in metres
    const [vx0, vy1] = toWorld(0, 0), [vx1, vy0] = toWorld(w, h);
    const visible = (b) => b[2] >= vx0 && b[0] <= vx1 && b[3] >= vy0 && b[1] <= vy1;
    const detailed = s > 0.6; // outlines only when zoomed in enough to see them

    for (const g of items.ground) {
      if (!visible(g.bbox)) continue;
      const road = S.roadOf.get(g.id);
      ctx.fillStyle = g.cls === "other" ? "#e4e0d4" : roadColour(road);
      ctx.fill(g.path, "evenodd");
      if (detailed && g.cls !== "other") {
        ctx.lineWidth = px;
        ctx.strokeStyle = "rgba(40,40,40,0.35)";
        ctx.setLineDash(g.cls === "parking" ? [3 * px, 2 * px] : []);
        ctx.stroke(g.path);
      }
    }
    ctx.setLineDash([]);
    if (S.wind && S.wind.image) {
      const L = S.wind.layer;
      ctx.globalAlpha = 0.55;
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(S.wind.image, L.x0_m - L.dx_m / 2, L.y0_m - L.dy_m / 2, L.nx * L.dx_m, L.ny * L.dy_m);
      ctx.globalAlpha = 1;
    }
    for (const b of items.buildings) {
      if (!visible(b.bbox)) continue;
      ctx.fillStyle = buildingColour(b.height_m);
      ctx.fill(b.path, "evenodd");
      if (detailed) { ctx.lineWidth = px; ctx.strokeStyle = "rgba(20,25,30,0.5)"; ctx.stroke(b.path); }
    }
    // Selection.
    const byId = S.pieceById;
    ctx.lineWidth = 3 * px;
    ctx.strokeStyle = "#111";
    for (const id of S.selection) { const g = byId.get(id); if (g) ctx.stroke(g.path); }
    ctx.lineWidth = 1.5 * px;
    ctx.strokeStyle = "#ffe94d";
    for (const id of S.selection) { const g = byId.get(id); if (g) ctx.stroke(g.path); }
    if (S.hover && S.hover.kind === "piece") {
      ctx.lineWidth = 2 * px; ctx.strokeStyle = "rgba(255,255,255,0.9)";
      ctx.stroke(S.hover.item.path);
    }
    // Targets.
    S.targets.forEach((t, i) => drawTarget(t, i, px));
    // Box selection.
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (S.drag && S.drag.kind === "box" && S.drag.moved) {
      const d = S.drag;
      ctx.strokeStyle = "#1b4fa0"; ctx.lineWidth = 1; ctx.setLineDash([4, 3]);
      ctx.fillStyle = "rgba(40,100,200,0.12)";
      const x = Math.min(d.sx, d.x), y = Math.min(d.sy, d.y);
      ctx.fillRect(x, y, Math.abs(d.x - d.sx), Math.abs(d.y - d.sy));
      ctx.strokeRect(x, y, Math.abs(d.x - d.sx), Math.abs(d.y - d.sy));
      ctx.setLineDash([]);
    }
    drawScale(w, h);
    const times = window.counterEditor.drawMs; // for the benchmark: how long each frame took
    if (times.length < 1000) times.push(performance.now() - t0);
    if (!window.counterEditor.firstRenderMs) {
      window.counterEditor.firstRenderMs = performance.now();
      document.body.dataset.ready = "1";
    }
  }

  function targetDrawPos(t, i) {
    const d = S.drag;
    if (d && d.kind === "move" && d.index === i && d.moved) return d.world;
    return [t.x, t.y];
  }
  function targetDrawHeading(t, i) {
    const d = S.drag;
    if (d && d.kind === "heading" && d.index === i && d.heading !== undefined) return d.heading;
    return t.heading_deg;
  }

  function drawTarget(t, i, px) {
    const type = typeOf(t.type);
    const [x, y] = targetDrawPos(t, i);
    const hd = targetDrawHeading(t, i) * Math.PI / 180;
    const grow = Math.max(1, 16 * px / type.length_m); // never smaller than 16 px long
    const L = type.length_m * grow, W = Math.max(type.width_m * grow, 7 * px);
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(-hd); // compass heading: clockwise from north (+y)
    ctx.beginPath();
    ctx.moveTo(-W / 2, -L / 2); ctx.lineTo(W / 2, -L / 2); ctx.lineTo(W / 2, L / 4);
    ctx.lineTo(0, L / 2); ctx.lineTo(-W / 2, L / 4); ctx.closePath();
    ctx.fillStyle = TYPE_COLOURS[typeIndex(t.type) % TYPE_COLOURS.length];
    ctx.fill();
    ctx.lineWidth = (i === S.selTarget ? 2.5 : 1) * px;
    ctx.strokeStyle = i === S.selTarget ? "#111" : "#fff";
    ctx.setLineDash(type.is_target ? [] : [3 * px, 2 * px]);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.restore();
    if (i === S.selTarget && S.mode === "targets") {
      const hx = x + Math.sin(hd) * HANDLE_PX * px, hy = y + Math.cos(hd) * HANDLE_PX * px;
      ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(hx, hy);
      ctx.lineWidth = 1.5 * px; ctx.strokeStyle = "#111"; ctx.stroke();
      ctx.beginPath(); ctx.arc(hx, hy, 6 * px, 0, 2 * Math.PI);
      ctx.fillStyle = "#ffe94d"; ctx.fill(); ctx.stroke();
    }
  }

  function drawScale(w, h) {
    const metres = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000];
    const m = metres.find((v) => v * S.view.scale >= 80) || 2000;
    const len = m * S.view.scale;
    ctx.fillStyle = "rgba(255,255,255,0.8)";
    ctx.fillRect(8, h - 28, len + 16, 22);
    ctx.fillStyle = "#222";
    ctx.fillRect(16, h - 12, len, 3);
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillText(`${m} m`, 16, h - 16);
  }

  function redraw() {
    if (!needsDraw) { needsDraw = true; requestAnimationFrame(draw); }
  }

  // ---- state, history --------------------------------------------------------------------

  function setRoads(state) {
    S.roads = state.roads;
    S.nextId = state.next_id;
    S.roadOf = new Map();
    S.roadById = new Map();
    for (const r of S.roads) {
      S.roadById.set(r.id, r);
      for (const p of r.polygons) S.roadOf.set(p, r);
    }
    const sel = $("assign-to");
    const keep = sel.value;
    sel.replaceChildren(...S.roads.map((r) => new Option(`${r.id} - ${r.name}`, r.id)));
    if (S.roadById.has(keep)) sel.value = keep;
  }

  const clone = (o) => JSON.parse(JSON.stringify(o));
  function snapshot() {
    return { edits: clone(S.edits), targets: clone(S.targets),
      roads: { roads: S.roads, next_id: S.nextId } };
  }
  function commit() { // record the current state as a new history entry
    S.history = S.history.slice(0, S.hpos + 1);
    S.history.push(snapshot());
    S.hpos = S.history.length - 1;
    refreshUi();
  }
  function restore(snap) {
    S.edits = clone(snap.edits);
    S.targets = clone(snap.targets);
    setRoads(snap.roads);
    if (S.selTarget >= S.targets.length) S.selTarget = -1;
    refreshUi();
  }
  function undo() { if (S.hpos > 0) { S.hpos--; restore(S.history[S.hpos]); say("Undone."); } }
  function redo() {
    if (S.hpos < S.history.length - 1) { S.hpos++; restore(S.history[S.hpos]); say("Redone."); }
  }
  function targetsDirty() { return JSON.stringify(S.targets) !== S.savedTargets; }
  function dirty() { return S.edits.length > 0 || targetsDirty(); }

  function refreshUi() {
    $("undo").disabled = S.hpos <= 0;
    $("redo").disabled = S.hpos >= S.history.length - 1;
    $("save").disabled = !dirty() || S.busy;
    const parts = [];
    if (S.edits.length) parts.push(`${S.edits.length} road edit${S.edits.length === 1 ? "" : "s"}`);
    if (targetsDirty()) parts.push("targets changed");
    $("dirty").textContent = parts.length ? `Unsaved: ${parts.join(", ")}` : "All saved";
    const sel = S.selection;
    if (!sel.length) $("selection").textContent = "No pieces selected.";
    else {
      const roads = [...new Set(sel.map((p) => (S.roadOf.get(p) || {}).id))];
      $("selection").textContent = `${sel.length} piece${sel.length === 1 ? "" : "s"} of ` +
        `${roads.length} road${roads.length === 1 ? "" : "s"}: ${roads.join(", ")}`;
    }
    const t = S.targets[S.selTarget];
    if (!t) { $("target-info").textContent = "No target selected."; $("heading").value = ""; }
    else {
      $("target-info").textContent = `${t.id || "new"} ${t.type} at (${t.x.toFixed(1)}, ` +
        `${t.y.toFixed(1)}), heading ${t.heading_deg.toFixed(1)}°` +
        (t.road ? `, on road ${t.road.id} at ${t.road.along_m.toFixed(1)} m` : "");
      if (document.activeElement !== $("heading")) $("heading").value = t.heading_deg.toFixed(1);
    }
    redraw();
  }

  // ---- road tools ------------------------------------------------------------------------

  async function tryEdit(edit, done) {
    const edits = S.edits.concat([edit]);
    try {
      const state = await api("POST", "/api/roads", { edits });
      S.edits = edits;
      setRoads(state);
      commit();
      say(done, "ok");
    } catch (e) {
      say(e.message, "error");
    }
  }
  const selRoads = () => [...new Set(S.selection.map((p) => S.roadOf.get(p)).filter(Boolean).map((r) => r.id))];

  function needSelection() {
    if (!S.selection.length) { say("Select road pieces first.", "error"); return false; }
    return true;
  }
  function merge() {
    if (!needSelection()) return;
    const roads = selRoads();
    if (roads.length < 2) { say("The selected pieces are all in one road: select pieces of two or more roads to merge them.", "error"); return; }
    const edit = { op: "merge", roads, into: roads[0] };
    const name = $("road-name").value.trim();
    if (name) edit.name = name;
    tryEdit(edit, `Merged ${roads.length} roads into ${roads[0]}.`);
  }
  function splitOff() {
    if (!needSelection()) return;
    const roads = selRoads();
    if (roads.length !== 1) { say("Split off needs pieces of one road.", "error"); return; }
    const edit = { op: "split", road: roads[0], polygons: [...S.selection], new_id: S.nextId };
    const name = $("road-name").value.trim();
    if (name) edit.name = name;
    tryEdit(edit, `Split ${S.selection.length} pieces off ${roads[0]} into ${S.nextId}.`);
  }
  function rename() {
    if (!needSelection()) return;
    const roads = selRoads(), name = $("road-name").value.trim();
    if (roads.length !== 1) { say("Rename needs pieces of one road.", "error"); return; }
    if (!name) { say("Type the new name first.", "error"); return; }
    tryEdit({ op: "rename", road: roads[0], name }, `Renamed ${roads[0]} to "${name}".`);
  }
  function assign(to) {
    if (!needSelection()) return;
    if (!to) { say("Choose a road to assign to.", "error"); return; }
    const edit = { op: "assign", road: to, polygons: [...S.selection] };
    const name = $("road-name").value.trim();
    if (name && !S.roadById.has(to)) edit.name = name;
    tryEdit(edit, `Assigned ${S.selection.length} pieces to ${to}.`);
  }

  // ---- target tools ----------------------------------------------------------------------

  // Ask the server where a target may go: snapped to a road, or checked where it is.
  async function placeAt(x, y, heading) {
    if ($("snap").checked) {
      const r = await api("POST", "/api/snap", { x, y, edits: S.edits });
      if (!r.ok) throw new Error(r.message);
      return { x: r.x, y: r.y, heading_deg: r.heading_deg, road: r.road };
    }
    const r = await api("POST", "/api/check", { x, y, edits: S.edits });
    if (!r.ok) throw new Error(r.message);
    return { x, y, heading_deg: heading, road: null };
  }

  async function addTarget(x, y) {
    const type = $("target-type").value;
    try {
      const p = await placeAt(x, y, 0);
      S.targets.push({ type, ...p });
      S.selTarget = S.targets.length - 1;
      commit();
      say(`Placed a ${type} at (${p.x.toFixed(1)}, ${p.y.toFixed(1)})` +
        (p.road ? ` on road ${p.road.id}.` : "."), "ok");
    } catch (e) {
      say(`Refused: ${e.message}`, "error");
    }
  }

  async function moveTarget(i, x, y) {
    const t = S.targets[i];
    try {
      const p = await placeAt(x, y, t.heading_deg);
      Object.assign(t, p);
      commit();
      say(`Moved to (${p.x.toFixed(1)}, ${p.y.toFixed(1)}).`, "ok");
    } catch (e) {
      say(`Refused: ${e.message}`, "error");
      refreshUi();
    }
  }

  function setHeading(i, deg) {
    const t = S.targets[i];
    if (!t || !Number.isFinite(deg)) return;
    t.heading_deg = ((deg % 360) + 360) % 360;
    t.road = null; // a chosen heading is the user's: the target becomes an explicit one
    commit();
  }

  function flip() {
    const t = S.targets[S.selTarget];
    if (!t) return;
    t.heading_deg = (t.heading_deg + 180) % 360;
    if (t.road) t.road.against = !t.road.against;
    commit();
  }

  function deleteTarget() {
    if (S.selTarget < 0) return;
    S.targets.splice(S.selTarget, 1);
    S.selTarget = -1;
    commit();
    say("Target deleted.", "ok");
  }

  // ---- saving ----------------------------------------------------------------------------

  async function save() {
    if (!dirty() || S.busy) return;
    S.busy = true;
    refreshUi();
    // (a pop-up target's or threat's properties from the file go back as they came)
    const keep = (t) => Object.fromEntries(
      ["appear_s", "lethal_radius_m", "kill_probability_per_s"].filter((k) => k in t)
        .map((k) => [k, t[k]]));
    const targets = targetsDirty() ? S.targets.map((t) => ({ type: t.type, x: t.x, y: t.y,
      heading_deg: t.heading_deg, road: t.road, ...keep(t) })) : null;
    try {
      const r = await api("POST", "/api/save", { edits: S.edits, targets });
      S.edits = [];
      setRoads(r.state.roads);
      S.targets = r.state.targets;
      S.savedTargets = JSON.stringify(S.targets);
      S.selTarget = -1;
      S.history = [];
      S.hpos = -1;
      commit();
      let text = `Saved ${r.written.join(", ")}.`;
      if (r.rules && !r.rules.reproduces) text += ` Note: ${r.rules.differences.join("; ")}.`;
      say(text, "ok");
    } catch (e) {
      say(`Not saved: ${e.message}`, "error");
    } finally {
      S.busy = false;
      refreshUi();
    }
  }

  // ---- hit tests -------------------------------------------------------------------------

  function itemAt(x, y) { // the topmost building or piece under a world point
    const near = grid.near(x, y);
    for (const it of near) {
      if (it.kind === "building" && hitCtx.isPointInPath(it.path, x, y, "evenodd")) return it;
    }
    for (const it of near) {
      if (it.kind === "piece" && it.cls !== "other" && hitCtx.isPointInPath(it.path, x, y, "evenodd")) return it;
    }
    return null;
  }
  function targetAt(sx, sy) {
    for (let i = S.targets.length - 1; i >= 0; i--) {
      const [tx, ty] = toScreen(S.targets[i].x, S.targets[i].y);
      if (Math.hypot(sx - tx, sy - ty) <= 10) return i;
    }
    return -1;
  }
  function handleAt(sx, sy) {
    const t = S.targets[S.selTarget];
    if (!t) return false;
    const [tx, ty] = toScreen(t.x, t.y);
    const h = t.heading_deg * Math.PI / 180;
    return Math.hypot(sx - (tx + Math.sin(h) * HANDLE_PX), sy - (ty - Math.cos(h) * HANDLE_PX)) <= 9;
  }

  function describe(sx, sy) {
    const [x, y] = toWorld(sx, sy);
    $("coords").textContent = `x ${x.toFixed(1)} m, y ${y.toFixed(1)} m`;
    const ti = targetAt(sx, sy);
    if (ti >= 0) {
      const t = S.targets[ti];
      S.hover = { kind: "target", index: ti };
      $("hover").textContent = `Target ${t.id || "(new)"}: ${t.type}, heading ` +
        `${t.heading_deg.toFixed(1)}°${t.road ? `, snapped to ${t.road.id}` : ""}`;
      return;
    }
    const it = itemAt(x, y);
    const prev = S.hover && S.hover.item;
    S.hover = it ? { kind: it.kind, item: it } : null;
    if (!it) $("hover").textContent = "Open ground.";
    else if (it.kind === "building")
      $("hover").textContent = `Building ${it.id}: ${it.height_m.toFixed(1)} m tall (roof ${it.roof_m.toFixed(1)} m)`;
    else {
      const r = S.roadOf.get(it.id);
      $("hover").textContent = `Piece ${it.id} (${it.cls}) in ` + (r ? `${r.id} "${r.name}"` : "no road");
    }
    if (prev !== (it || undefined)) redraw();
  }

  // ---- pointer ---------------------------------------------------------------------------

  function pos(e) { const r = canvas.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; }

  canvas.addEventListener("pointerdown", (e) => {
    const [sx, sy] = pos(e);
    canvas.setPointerCapture(e.pointerId);
    let kind = "pan";
    let index = -1;
    if (e.button === 0 && S.mode === "targets") {
      if (handleAt(sx, sy)) { kind = "heading"; index = S.selTarget; }
      else if ((index = targetAt(sx, sy)) >= 0) { kind = "move"; S.selTarget = index; refreshUi(); }
      else kind = "place-or-pan";
    } else if (e.button === 0 && e.shiftKey) kind = "box";
    else if (e.button === 0) kind = "select-or-pan";
    S.drag = { kind, index, sx, sy, x: sx, y: sy, shift: e.shiftKey, moved: false,
      cx: S.view.cx, cy: S.view.cy };
  });

  canvas.addEventListener("pointermove", (e) => {
    const [sx, sy] = pos(e);
    const d = S.drag;
    if (!d) { describe(sx, sy); return; }
    d.x = sx; d.y = sy;
    if (!d.moved && Math.hypot(sx - d.sx, sy - d.sy) > DRAG_PX) d.moved = true;
    if (!d.moved) return;
    if (d.kind === "pan" || d.kind === "select-or-pan" || d.kind === "place-or-pan") {
      S.view.cx = d.cx - (sx - d.sx) / S.view.scale;
      S.view.cy = d.cy + (sy - d.sy) / S.view.scale;
    } else if (d.kind === "move") {
      d.world = toWorld(sx, sy);
    } else if (d.kind === "heading") {
      const t = S.targets[d.index];
      const [tx, ty] = toScreen(t.x, t.y);
      d.heading = ((Math.atan2(sx - tx, -(sy - ty)) * 180 / Math.PI) + 360) % 360;
    }
    redraw();
  });

  canvas.addEventListener("pointerup", (e) => {
    const d = S.drag;
    S.drag = null;
    if (!d) return;
    const [sx, sy] = pos(e);
    const [x, y] = toWorld(sx, sy);
    if (d.kind === "box") {
      if (d.moved) {
        const [ax, ay] = toWorld(Math.min(d.sx, sx), Math.max(d.sy, sy));
        const [bx, by] = toWorld(Math.max(d.sx, sx), Math.min(d.sy, sy));
        const inside = grid.box(ax, ay, bx, by).filter((it) => it.kind === "piece" && it.cls !== "other" &&
          it.bbox[0] >= ax && it.bbox[2] <= bx && it.bbox[1] >= ay && it.bbox[3] <= by);
        for (const it of inside) if (!S.selection.includes(it.id)) S.selection.push(it.id);
        say(`${inside.length} piece${inside.length === 1 ? "" : "s"} in the box.`);
      } else toggle(x, y, true);
    } else if (d.kind === "select-or-pan" && !d.moved) toggle(x, y, false);
    else if (d.kind === "place-or-pan" && !d.moved) {
      if (targetAt(sx, sy) < 0) addTarget(x, y);
    } else if (d.kind === "move" && d.moved) moveTarget(d.index, x, y);
    else if (d.kind === "heading" && d.heading !== undefined) setHeading(d.index, d.heading);
    refreshUi();
  });

  function toggle(x, y, additive) {
    const it = itemAt(x, y);
    if (!it || it.kind !== "piece") { if (!additive) S.selection = []; return; }
    const k = S.selection.indexOf(it.id);
    if (additive) { if (k >= 0) S.selection.splice(k, 1); else S.selection.push(it.id); }
    else S.selection = [it.id];
  }

  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const [sx, sy] = pos(e);
    const [x, y] = toWorld(sx, sy);
    const f = Math.exp(-e.deltaY * 0.0015);
    S.view.scale = Math.min(200, Math.max(0.05, S.view.scale * f));
    const [x2, y2] = toWorld(sx, sy); // keep the point under the cursor fixed
    S.view.cx += x - x2; S.view.cy += y - y2;
    redraw();
  }, { passive: false });

  canvas.addEventListener("pointerleave", () => { S.hover = null; redraw(); });

  // ---- wind ------------------------------------------------------------------------------

  async function loadWind() {
    if (!$("wind-on").checked) { S.wind = null; redraw(); return; }
    const z = Number($("wind-z").value);
    try {
      const layer = await api("GET", `/api/wind?z_m=${encodeURIComponent(z)}`);
      const img = document.createElement("canvas");
      img.width = layer.nx; img.height = layer.ny;
      const c = img.getContext("2d");
      const data = c.createImageData(layer.nx, layer.ny);
      const low = layer.min_mps, top = layer.max_mps, span = (top - low) || 1;
      layer.speed_mps.forEach((v, k) => {
        if (v === null) return; // inside a building: transparent
        const [r, g, b] = windColour((v - low) / span);
        data.data.set([r, g, b, 255], 4 * k);
      });
      c.putImageData(data, 0, 0);
      S.wind = { layer, image: img };
      say(`Wind speed at ${z} m: ${low.toFixed(1)} (blue) to ${top.toFixed(1)} m/s (orange).`);
    } catch (e) {
      S.wind = null;
      say(e.message, "error");
    }
    redraw();
  }

  // ---- wiring ----------------------------------------------------------------------------

  function setMode(mode) {
    S.mode = mode;
    document.body.className = `mode-${mode}`;
    refreshUi();
  }

  function wire() {
    $("mode-roads").addEventListener("change", () => setMode("roads"));
    $("mode-targets").addEventListener("change", () => setMode("targets"));
    $("undo").addEventListener("click", undo);
    $("redo").addEventListener("click", redo);
    $("save").addEventListener("click", save);
    $("merge").addEventListener("click", merge);
    $("split").addEventListener("click", splitOff);
    $("rename").addEventListener("click", rename);
    $("assign").addEventListener("click", () => assign($("assign-to").value));
    $("new-road").addEventListener("click", () => assign(S.nextId));
    $("clear-selection").addEventListener("click", () => { S.selection = []; refreshUi(); });
    $("flip").addEventListener("click", flip);
    $("delete-target").addEventListener("click", deleteTarget);
    $("heading").addEventListener("change", () => setHeading(S.selTarget, Number($("heading").value)));
    $("wind-on").addEventListener("change", loadWind);
    $("wind-z").addEventListener("change", loadWind);
    window.addEventListener("resize", redraw);
    window.addEventListener("keydown", (e) => {
      if (e.target instanceof HTMLInputElement && e.target.type !== "checkbox" && e.target.type !== "radio") return;
      const mod = e.ctrlKey || e.metaKey;
      if (mod && e.key.toLowerCase() === "z" && !e.shiftKey) { e.preventDefault(); undo(); }
      else if (mod && (e.key.toLowerCase() === "y" || (e.key.toLowerCase() === "z" && e.shiftKey))) { e.preventDefault(); redo(); }
      else if (mod && e.key.toLowerCase() === "s") { e.preventDefault(); save(); }
      else if ((e.key === "Delete" || e.key === "Backspace") && S.mode === "targets") deleteTarget();
      else if (e.key === "Escape") { S.selection = []; S.selTarget = -1; refreshUi(); }
    });
    window.addEventListener("beforeunload", (e) => {
      if (dirty()) { e.preventDefault(); e.returnValue = ""; }
    });
  }

  async function start() {
    window.counterEditor = { firstRenderMs: 0, drawMs: [], toScreen, toWorld, state: S };
    wire();
    try {
      S.scene = await api("GET", "/api/scene");
    } catch (e) {
      say(`Cannot load the city: ${e.message}`, "error");
      return;
    }
    const sc = S.scene;
    maxHeight = Math.max(1, ...sc.buildings.map((b) => b.height_m));
    items.buildings = sc.buildings.map((b) => ({ kind: "building", id: b.id, height_m: b.height_m,
      roof_m: b.roof_m, ...buildPath(b.rings) }));
    items.ground = sc.ground.map((g) => ({ kind: "piece", id: g.id, cls: g.class, ...buildPath(g.rings) }));
    S.pieceById = new Map(items.ground.map((g) => [g.id, g]));
    grid = buildGrid([...items.buildings, ...items.ground], sc.bounds_m);
    $("target-type").replaceChildren(...sc.types.map((t) =>
      new Option(`${t.number} ${t.name}${t.is_target ? "" : " (decoy)"}`, t.name)));
    if (sc.wind) {
      $("wind-tools").hidden = false;
      $("wind-z").min = sc.wind.z_min_m; $("wind-z").max = sc.wind.z_max_m;
      $("wind-z").step = sc.wind.dz_m || 1;
    }
    setRoads(sc.roads);
    S.targets = sc.targets;
    S.savedTargets = JSON.stringify(S.targets);
    fitView();
    commit();
    setMode("roads");
    draw();
    document.title = `counter edit: ${sc.files.city}`;
  }

  start();
})();
