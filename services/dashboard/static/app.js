// eldercare dashboard: live rooms, people, heights, alarms and health over server-sent events.
// Vanilla JS, no build step. Text from the bus goes into the page as text (textContent), never as HTML.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const OPEN = ["suspected", "confirmed", "acknowledged"];
const ACKABLE = ["suspected", "confirmed"];
const TOKEN_KEY = "eldercare.api_token";
const BY_KEY = "eldercare.by";

const state = {
  layout: null,
  rooms: {},        // room id -> {layout, people: Map(id -> person), svg, peopleLayer, markers, charts}
  alarms: [],
  skew: 0,          // server clock - browser clock, seconds
  pending: null,    // the action waiting for a token: {alarmId, action}
};

// ------------------------------------------------------------------ helpers
function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function svg(tag, attrs = {}, text) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function serverNow() { return Date.now() / 1000 + state.skew; }

function noteServerTime(now) { if (typeof now === "number") state.skew = now - Date.now() / 1000; }

function fmtTime(t) {
  if (!t) return "";
  return new Date(t * 1000).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit", second: "2-digit" });
}

function fmtDuration(s) {
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return h ? `${h}:${String(m).padStart(2, "0")}:${String(r).padStart(2, "0")}` : `${m}:${String(r).padStart(2, "0")}`;
}

function badgeCell(cls, text) {
  const td = el("td");
  td.append(el("span", { class: `badge ${cls}` }, text));
  return td;
}

function notice(text, kind = "info") {
  const n = document.getElementById("notice");
  n.textContent = text;
  n.dataset.kind = kind;
  n.hidden = !text;
}

// ------------------------------------------------------------------ layout
function buildLayout(layout) {
  state.layout = layout;
  state.rooms = {};
  document.getElementById("site-name").textContent = layout.site;
  document.title = `eldercare · ${layout.site}`;
  const rooms = document.getElementById("rooms");
  rooms.replaceChildren();
  for (const room of layout.rooms) rooms.append(buildRoom(room));
}

function buildRoom(room) {
  const [x0, y0] = room.bounds.min, [x1, y1] = room.bounds.max;
  const pad = 0.35;
  const card = el("article", { class: "room", "data-room": room.id });
  card.append(el("h2", {}, room.name));
  const map = svg("svg", {
    class: "map", "data-room": room.id, role: "img", "aria-label": `map of ${room.name}`,
    viewBox: `${x0 - pad} ${-(y1 + pad)} ${x1 - x0 + 2 * pad} ${y1 - y0 + 2 * pad}`,
  });
  // SVG y grows downwards; the room's y grows away from the viewer: draw at (x, -y).
  map.append(svg("rect", { class: "outline", x: x0, y: -y1, width: x1 - x0, height: y1 - y0 }));
  for (const f of room.furniture) {
    map.append(svg("rect", { class: "furniture", "data-furniture-id": f.id, x: f.min[0], y: -f.max[1],
      width: f.max[0] - f.min[0], height: f.max[1] - f.min[1] }));
    map.append(svg("text", { class: "label", x: (f.min[0] + f.max[0]) / 2, y: -(f.min[1] + f.max[1]) / 2 }, f.kind || f.id));
  }
  for (const z of room.zones) {
    map.append(svg("rect", { class: `zone zone-${z.kind}`, "data-zone-id": z.id, x: z.min[0], y: -z.max[1],
      width: z.max[0] - z.min[0], height: z.max[1] - z.min[1] }));
    map.append(svg("text", { class: "label zone-label", x: z.min[0] + 0.05, y: -z.max[1] + 0.2 }, z.id));
  }
  for (const c of room.cameras) {
    if (!c.position) continue;
    const g = svg("g", { class: "camera", "data-camera-id": c.id, "data-health": "unknown" });
    const [cx, cy] = c.position;
    if (c.direction) g.append(svg("line", { x1: cx, y1: -cy, x2: cx + 0.45 * c.direction[0], y2: -(cy + 0.45 * c.direction[1]) }));
    g.append(svg("circle", { cx, cy: -cy, r: 0.09 }));
    g.append(svg("title", {}, `camera ${c.id}`));
    map.append(g);
  }
  const markers = svg("g", { class: "alarm-markers" });
  const peopleLayer = svg("g", { class: "people" });
  map.append(markers, peopleLayer);
  card.append(map);
  const charts = el("div", { class: "charts", "data-room": room.id });
  card.append(el("h3", {}, "Height above the floor"), charts);
  card.append(el("p", { class: "muted empty-room" }, "Nobody seen."));
  state.rooms[room.id] = { layout: room, people: new Map(), svg: map, peopleLayer, markers, charts, card };
  return card;
}

// ------------------------------------------------------------------ people
function applyRoom(ev) {
  const r = state.rooms[ev.room];
  if (!r) return;
  noteServerTime(ev.now);
  if (ev.full) r.people.clear();
  const keep = new Set(ev.ids);
  for (const id of [...r.people.keys()]) if (!keep.has(id)) r.people.delete(id);
  for (const p of ev.people) {
    let cur = r.people.get(p.id);
    if (!cur) { cur = { id: p.id, points: [] }; r.people.set(p.id, cur); }
    Object.assign(cur, { colour: p.colour, live: p.live, cameras: p.cameras });
    const lastT = cur.points.length ? cur.points[cur.points.length - 1][0] : -Infinity;
    for (const pt of p.points) if (pt[0] > lastT) cur.points.push(pt);
  }
  const horizon = ev.now - state.layout.height_s;
  for (const p of r.people.values()) {
    while (p.points.length && p.points[0][0] < horizon) p.points.shift();
  }
  drawPeople(r, ev.now);
  drawCharts(r, ev.now);
}

function drawPeople(r, now) {
  const low = r.layout.floor_height_m;
  const layer = r.peopleLayer;
  const nodes = new Map([...layer.children].map((g) => [Number(g.dataset.trackId), g]));
  for (const [id, g] of nodes) if (!r.people.has(id)) g.remove();
  for (const p of r.people.values()) {
    if (!p.points.length) continue;
    let g = nodes.get(p.id);
    if (!g) {
      g = svg("g", { class: "person", "data-track-id": p.id });
      g.append(svg("polyline", { class: "trail" }), svg("circle", { class: "body", r: 0.16 }),
        svg("text", { class: "person-label" }), svg("title"));
      layer.append(g);
    }
    const [t, x, y, z] = p.points[p.points.length - 1];
    const trail = p.points.filter((pt) => pt[0] >= now - state.layout.trail_s);
    g.dataset.x = x.toFixed(2); g.dataset.y = y.toFixed(2); g.dataset.z = z.toFixed(2);
    g.dataset.live = String(p.live);
    g.dataset.low = String(z < low);
    g.dataset.trail = String(trail.length);
    const [line, body, label, title] = g.children;
    line.setAttribute("points", trail.map((pt) => `${pt[1].toFixed(3)},${(-pt[2]).toFixed(3)}`).join(" "));
    line.setAttribute("stroke", p.colour);
    body.setAttribute("cx", x); body.setAttribute("cy", -y);
    body.setAttribute("fill", p.colour);
    label.setAttribute("x", x + 0.22); label.setAttribute("y", -y - 0.12);
    label.textContent = `#${p.id} ${z.toFixed(2)} m`;
    title.textContent = `person #${p.id}: (${x.toFixed(2)}, ${y.toFixed(2)}) m, ${z.toFixed(2)} m above the floor` +
      (p.live ? "" : " (lost)") + (p.cameras && p.cameras.length ? `; seen by ${p.cameras.join(", ")}` : "");
  }
  r.card.querySelector(".empty-room").hidden = r.people.size > 0;
}

function drawCharts(r, now) {
  const span = state.layout.height_s;
  const existing = new Map([...r.charts.children].map((d) => [Number(d.dataset.trackId), d]));
  for (const [id, d] of existing) if (!r.people.has(id)) d.remove();
  for (const p of r.people.values()) {
    let box = existing.get(p.id);
    if (!box) {
      box = el("figure", { class: "chart", "data-track-id": p.id });
      box.append(el("canvas", { width: 360, height: 110, "data-track-id": p.id }), el("figcaption"));
      r.charts.append(box);
    }
    const canvas = box.querySelector("canvas");
    const last = p.points[p.points.length - 1];
    canvas.dataset.samples = String(p.points.length);
    canvas.dataset.lastZ = last ? last[3].toFixed(2) : "";
    box.querySelector("figcaption").textContent = `#${p.id}` + (last ? `: ${last[3].toFixed(2)} m` : "") + (p.live ? "" : " (lost)");
    plotHeights(canvas, p, now, span, r.layout.floor_height_m);
  }
}

function plotHeights(canvas, p, now, span, floorHeight) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, left = 34, bottom = 16, top = 6, zmax = 2.0;
  const X = (t) => left + (W - left - 4) * (1 - (now - t) / span);
  const Y = (z) => top + (H - top - bottom) * (1 - Math.min(Math.max(z, 0), zmax) / zmax);
  ctx.clearRect(0, 0, W, H);
  ctx.font = "10px sans-serif";
  ctx.fillStyle = "#666";
  ctx.strokeStyle = "#ddd";
  ctx.lineWidth = 1;
  for (const z of [0, 1, 2]) {
    ctx.beginPath(); ctx.moveTo(left, Y(z)); ctx.lineTo(W - 4, Y(z)); ctx.stroke();
    ctx.fillText(`${z} m`, 4, Y(z) + 3);
  }
  for (const s of [span, span / 2]) ctx.fillText(`−${s} s`, X(now - s), H - 3);
  ctx.fillText("now", W - 26, H - 3);
  ctx.strokeStyle = "#c0392b";
  ctx.setLineDash([4, 3]);
  ctx.beginPath(); ctx.moveTo(left, Y(floorHeight)); ctx.lineTo(W - 4, Y(floorHeight)); ctx.stroke();
  ctx.setLineDash([]);
  ctx.strokeStyle = p.colour || "#333";
  ctx.lineWidth = 2;
  ctx.beginPath();
  p.points.forEach(([t, , , z], i) => (i ? ctx.lineTo(X(t), Y(z)) : ctx.moveTo(X(t), Y(z))));
  ctx.stroke();
}

// ------------------------------------------------------------------ alarms
function applyAlarms(ev) {
  noteServerTime(ev.now);
  state.alarms = ev.alarms;
  drawAlarms();
}

function mergeAlarm(a) {
  const i = state.alarms.findIndex((x) => x.alarm_id === a.alarm_id);
  if (i >= 0 && (state.alarms[i].t || 0) > (a.t || 0)) return;
  if (i >= 0) state.alarms[i] = { ...state.alarms[i], ...a }; else state.alarms.unshift(a);
  drawAlarms();
}

function drawAlarms() {
  const body = document.querySelector("#alarms tbody");
  const now = serverNow();
  body.replaceChildren();
  for (const a of state.alarms) {
    const tr = el("tr", { "data-alarm-id": a.alarm_id, "data-state": a.state, "data-kind": a.kind });
    tr.append(badgeCell(`state-${a.state}`, a.state));
    tr.append(el("td", {}, a.kind.replace("_", " ")), el("td", {}, a.room), el("td", {}, fmtTime(a.started)));
    tr.append(el("td", { class: "duration" }, OPEN.includes(a.state) ? fmtDuration(now - a.started) : ""));
    const reason = el("td", { class: "reason" }, a.reason + (a.by && !a.reason.includes(a.by) ? ` (${a.by})` : ""));
    if (a.track_ids && a.track_ids.length) reason.append(el("span", { class: "tracks muted" }, ` · tracks ${a.track_ids.join(", ")}`));
    tr.append(reason);
    const actions = el("td", { class: "actions" });
    if (ACKABLE.includes(a.state)) actions.append(el("button", { class: "ack", type: "button", "data-alarm-id": a.alarm_id }, "Acknowledge"));
    if (OPEN.includes(a.state)) actions.append(el("button", { class: "resolve", type: "button", "data-alarm-id": a.alarm_id }, "Resolve"));
    tr.append(actions);
    body.append(tr);
  }
  document.getElementById("no-alarms").hidden = state.alarms.length > 0;
  drawAlarmMarkers();
}

function drawAlarmMarkers() {
  for (const r of Object.values(state.rooms)) r.markers.replaceChildren();
  for (const a of state.alarms) {
    const r = state.rooms[a.room];
    if (!r || !OPEN.includes(a.state) || typeof a.x !== "number" || typeof a.y !== "number") continue;
    const g = svg("g", { class: `alarm-marker state-${a.state}`, "data-alarm-id": a.alarm_id });
    const s = 0.25;
    g.append(svg("line", { x1: a.x - s, y1: -a.y - s, x2: a.x + s, y2: -a.y + s }),
      svg("line", { x1: a.x - s, y1: -a.y + s, x2: a.x + s, y2: -a.y - s }), svg("title", {}, `${a.kind} alarm: ${a.state}`));
    r.markers.append(g);
  }
}

function tickDurations() {  // only the "for" cells: rebuilding rows would pull buttons from under a click
  const now = serverNow();
  for (const a of state.alarms) {
    if (!OPEN.includes(a.state)) continue;
    const td = document.querySelector(`#alarms tr[data-alarm-id="${CSS.escape(a.alarm_id)}"] td.duration`);
    if (td) td.textContent = fmtDuration(now - a.started);
  }
}

async function act(alarmId, action) {
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (!token) { askToken({ alarmId, action }); return; }
  const verb = action === "ack" ? "acknowledge" : "resolve";
  let res;
  try {
    res = await fetch(`/alarms/${encodeURIComponent(alarmId)}/${action}`, {
      method: "POST",
      headers: { "Authorization": `Bearer ${token}`, "Content-Type": "application/json" },
      body: JSON.stringify({ by: sessionStorage.getItem(BY_KEY) || "dashboard" }),
    });
  } catch (err) {
    notice(`Could not ${verb} ${alarmId}: the alarm service did not answer (${err}).`, "error");
    return;
  }
  let body = {};
  try { body = await res.json(); } catch (_) { /* not JSON */ }
  if (res.status === 401) {
    sessionStorage.removeItem(TOKEN_KEY);
    askToken({ alarmId, action }, `The token was refused: ${body.detail || res.statusText}. Try again.`);
    return;
  }
  if (!res.ok) { notice(`Could not ${verb} ${alarmId}: ${body.detail || res.statusText}`, "error"); return; }
  notice(`${alarmId}: ${body.state}.`, "ok");
  mergeAlarm(body);
}

function askToken(pending, error) {
  state.pending = pending || null;
  const err = document.getElementById("token-error");
  err.textContent = error || "";
  err.hidden = !error;
  document.getElementById("by-input").value = sessionStorage.getItem(BY_KEY) || "";
  document.getElementById("token-input").value = "";
  const dialog = document.getElementById("token-dialog");
  if (!dialog.open) dialog.showModal();
  document.getElementById("token-input").focus();
}

function setupToken() {
  const dialog = document.getElementById("token-dialog");
  const button = document.getElementById("token-button");
  const refresh = () => { button.textContent = sessionStorage.getItem(TOKEN_KEY) ? "Sign out" : "Sign in"; };
  button.addEventListener("click", () => {
    if (sessionStorage.getItem(TOKEN_KEY)) { sessionStorage.removeItem(TOKEN_KEY); refresh(); notice("Signed out."); }
    else askToken(null);
  });
  document.getElementById("token-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const token = document.getElementById("token-input").value.trim();
    if (!token) return;
    sessionStorage.setItem(TOKEN_KEY, token);
    const by = document.getElementById("by-input").value.trim();
    if (by) sessionStorage.setItem(BY_KEY, by); else sessionStorage.removeItem(BY_KEY);
    dialog.close();
    refresh();
    const p = state.pending;
    state.pending = null;
    if (p) act(p.alarmId, p.action);
  });
  document.getElementById("token-cancel").addEventListener("click", () => { state.pending = null; dialog.close(); });
  document.querySelector("#alarms tbody").addEventListener("click", (e) => {
    const b = e.target.closest("button[data-alarm-id]");
    if (b) act(b.dataset.alarmId, b.classList.contains("ack") ? "ack" : "resolve");
  });
  refresh();
}

// ------------------------------------------------------------------ health
function applyHealth(ev) {
  noteServerTime(ev.now);
  const bus = document.getElementById("bus-problem");
  bus.textContent = ev.bus ? `The alarm service has lost the bus (${ev.bus}): what this page shows may be out of date.` : "";
  bus.hidden = !ev.bus;
  const age = (s) => (s === null || s === undefined ? "never" : `${fmtDuration(s)} ago`);
  const services = document.querySelector("#services tbody");
  services.replaceChildren();
  for (const s of ev.services) {
    const tr = el("tr", { "data-service": `${s.service}/${s.instance}`, "data-health": s.health });
    tr.append(el("td", {}, `${s.service} ${s.instance}`));
    tr.append(badgeCell(`health-${s.health}`, s.health));
    tr.append(el("td", {}, age(s.status_age_s)), el("td", { class: "reason" }, s.reasons.join("; ")));
    services.append(tr);
  }
  const cameras = document.querySelector("#cameras tbody");
  cameras.replaceChildren();
  for (const c of ev.cameras) {
    const tr = el("tr", { "data-camera": `${c.room}/${c.camera}`, "data-health": c.health });
    tr.append(el("td", {}, `${c.room} ${c.camera}`));
    tr.append(badgeCell(`health-${c.health}`, c.health));
    tr.append(el("td", {}, c.fps === null ? "" : c.fps.toFixed(1)));
    tr.append(el("td", {}, c.last_frame_age_s === null ? "" : `${c.last_frame_age_s.toFixed(1)} s ago`));
    tr.append(el("td", { class: "reason" }, c.reason || ""));
    cameras.append(tr);
    const r = state.rooms[c.room];
    const g = r && r.svg.querySelector(`g.camera[data-camera-id="${CSS.escape(c.camera)}"]`);
    if (g) g.dataset.health = c.health;
  }
}

// ------------------------------------------------------------------ stream
function connect() {
  const conn = document.getElementById("conn");
  const es = new EventSource("/events");
  const on = (name, fn) => es.addEventListener(name, (e) => {
    try { fn(JSON.parse(e.data)); } catch (err) { console.error(`dashboard: bad ${name} event`, err); }
  });
  on("layout", buildLayout);
  on("room", applyRoom);
  on("alarms", applyAlarms);
  on("health", applyHealth);
  es.addEventListener("open", () => { conn.dataset.state = "open"; conn.textContent = "live"; });
  es.addEventListener("error", () => { conn.dataset.state = "closed"; conn.textContent = "reconnecting…"; });
  setInterval(() => {
    document.getElementById("clock").textContent = fmtTime(serverNow());
    tickDurations();
  }, 1000);
}

document.addEventListener("DOMContentLoaded", () => { setupToken(); connect(); });
