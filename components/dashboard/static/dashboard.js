// The dashboard page: one WebSocket for the live view (a snapshot, then
// updates), the HTTP API for the map, the form's choices, submit and cancel.
// Plain JS and SVG, no build step (docs/dashboard.md).
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const S = {
  top: "", fleet: false, clock: null,
  robots: new Map(),      // name -> RobotView (its `live` replaced by updates)
  tasks: new Map(),       // id -> TaskRow
  reschedules: new Map(), // n -> Reschedule
  feed: new Map(),        // n -> FeedItem
  logs: new Map(),        // n -> LogItem (the peers' log lines)
  layout: null, form: null,
};
const COLOURS = ["#7b3fb5", "#d35400", "#16a085", "#2c3e50", "#c0392b", "#2980b9"];
const OPEN = new Set(["accepted", "scheduled", "running"]);
const SVGNS = "http://www.w3.org/2000/svg";

// -- helpers ------------------------------------------------------------------
function el(tag, attrs = {}, text = "") {
  const e = tag.startsWith("svg:") ? document.createElementNS(SVGNS, tag.slice(4)) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, v);
  if (text !== "") e.textContent = text;
  return e;
}
function api(path, options = {}) {
  const headers = Object.assign({ "content-type": "application/json" }, options.headers || {});
  if (TOKEN) headers.authorization = "Bearer " + TOKEN;
  return fetch(path, Object.assign({}, options, { headers }));
}
function missionNow() {
  if (!S.clock) return 0;
  const t = (Date.now() / 1000 - S.clock.epoch) * S.clock.speed;
  let heard = 0;
  for (const r of S.robots.values()) heard = Math.max(heard, r.live.t_s || 0);
  return Math.max(t, heard);
}
// mission seconds -> the building's time of day
function tod(t, seconds = false) {
  if (t === null || t === undefined) return "";
  const day = S.clock ? S.clock.day_start_s : 0;
  let s = Math.floor((day + t) % 86400);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60);
  s = s % 60;
  const hm = String(h).padStart(2, "0") + ":" + String(m).padStart(2, "0");
  return seconds ? hm + ":" + String(s).padStart(2, "0") : hm;
}
function mission(t) {
  const s = Math.floor(t), h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return (h ? h + ":" + String(m).padStart(2, "0") : String(m)) + ":" + String(r).padStart(2, "0");
}
function colourOf(name) {
  const names = [...S.robots.keys()].sort();
  return COLOURS[Math.max(0, names.indexOf(name)) % COLOURS.length];
}

// -- the live socket ------------------------------------------------------------
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(proto + "//" + location.host + "/api/live" + (TOKEN ? "?token=" + encodeURIComponent(TOKEN) : ""));
  const conn = document.getElementById("conn");
  ws.onopen = () => { conn.textContent = "live"; conn.className = ""; };
  ws.onclose = () => { conn.textContent = "reconnecting…"; conn.className = "off"; setTimeout(connect, 1000); };
  ws.onmessage = (msg) => {
    const m = JSON.parse(msg.data);
    if (m.kind === "snapshot") snapshot(m.view); else if (m.kind === "update") update(m.update);
    schedule();
  };
}
function snapshot(v) {
  S.top = v.top; S.fleet = v.fleet; S.clock = v.clock;
  S.robots = new Map(v.robots.map((r) => [r.name, r]));
  S.tasks = new Map(v.tasks.map((t) => [t.id, t]));
  S.reschedules = new Map(v.reschedules.map((r) => [r.n, r]));
  S.feed = new Map(v.feed.map((f) => [f.n, f]));
  S.logs = new Map((v.logs || []).map((l) => [l.n, l]));
  document.getElementById("top").textContent = (v.fleet ? "fleet " : "robot ") + v.top;
  document.body.classList.toggle("fleet", v.fleet);
}
function update(u) {
  for (const r of u.robots) S.robots.set(r.name, r);
  for (const l of u.live) { const r = S.robots.get(l.name); if (r) r.live = l; else S.robots.set(l.name, { name: l.name, live: l, schedule: null, first_plans: [], executed: [], tasks: [] }); }
  for (const t of u.tasks) S.tasks.set(t.id, t);
  for (const r of u.reschedules) S.reschedules.set(r.n, r);
  for (const f of u.feed) S.feed.set(f.n, f);
  for (const l of (u.logs || [])) S.logs.set(l.n, l);
  while (S.logs.size > 500) S.logs.delete(S.logs.keys().next().value); // as many as the board keeps
}
let pending = false;
function schedule() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => { pending = false; render(); });
}
function render() {
  renderHeader(); renderMap(); renderGantt(); renderTasks(); renderFeed(); renderLogs();
}

// -- header ---------------------------------------------------------------------
function renderHeader() {
  const now = missionNow();
  document.getElementById("clock").textContent = tod(now, true) + "  (mission " + mission(now) + ")";
  const peers = [...S.robots.values()].map((r) => r.name + ": " + (r.live.peers.join(" ") || "no peers"));
  document.getElementById("peers").textContent = peers.join(" · ");
}

// -- the map --------------------------------------------------------------------
function renderMap() {
  const L = S.layout, svg = document.getElementById("map");
  if (!L) return;
  // on a narrow screen (a phone) the floors one above the other, so the map keeps its size
  const stacked = (svg.clientWidth || 800) < 560 && L.floors.length > 1;
  const W = stacked ? 300 : 300 * L.width, H = stacked ? 300 * L.floors.length : 300;
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  svg.dataset.stacked = String(stacked);
  svg.replaceChildren();
  const floorOf = (p) => L.floors.indexOf(p.floor);
  const at = new Map(L.places.map((p) => [p.name, stacked
    ? [(p.x - floorOf(p) * 1.25) * 300, p.y * 300 + floorOf(p) * 300]
    : [p.x * 300, p.y * H]]));
  L.floors.forEach((f, k) => {
    const [fx, fy] = stacked ? [0, k * 300] : [k * 375, 0];
    svg.append(el("svg:rect", { class: "floor", x: fx + 2, y: fy + 2, width: 296, height: 296, rx: 6 }));
    svg.append(el("svg:text", { class: "floor-label", x: fx + 8, y: fy + 14 }, "floor " + f));
  });
  const blocked = new Set();
  for (const r of S.robots.values()) for (const p of r.live.blocked) { blocked.add(p.a + "|" + p.b); blocked.add(p.b + "|" + p.a); }
  for (const p of L.passages) {
    const [x1, y1] = at.get(p.a), [x2, y2] = at.get(p.b);
    const isBlocked = blocked.has(p.a + "|" + p.b);
    const cls = "passage" + (p.between_floors ? " between" : "") + (isBlocked ? " blocked" : "");
    const line = el("svg:line", { class: cls, x1, y1, x2, y2, "data-path": p.a + "-" + p.b });
    line.append(el("svg:title", {}, `${p.a} – ${p.b}: ${p.travel_s} s${isBlocked ? " (blocked)" : ""}`));
    svg.append(line);
    if (isBlocked) svg.append(el("svg:text", { class: "blocked-mark", x: (x1 + x2) / 2 - 4, y: (y1 + y2) / 2 + 4 }, "✕"));
  }
  for (const p of L.places) {
    const [x, y] = at.get(p.name);
    const g = el("svg:g", { class: "place " + p.kind, "data-place": p.name });
    g.append(el("svg:circle", { cx: x, cy: y, r: 5 }));
    const right = p.x - L.floors.indexOf(p.floor) * 1.25 > 0.7; // near the box's right edge: the label to the left
    g.append(el("svg:text", right ? { x: x - 7, y: y - 5, "text-anchor": "end" } : { x: x + 7, y: y - 5 }, p.name));
    g.append(el("svg:title", {}, `${p.name} (${p.kind}, floor ${p.floor})`));
    svg.append(g);
  }
  const robots = [...S.robots.values()];
  robots.forEach((r, k) => {
    const pos = robotAt(r, at);
    if (!pos) return;
    const colour = colourOf(r.name);
    const g = el("svg:g", { class: "robot", "data-robot": r.name });
    const dx = (k - (robots.length - 1) / 2) * 7; // robots at one place side by side
    g.append(el("svg:circle", { cx: pos[0] + dx, cy: pos[1], r: 7, fill: colour }));
    g.append(el("svg:text", { x: pos[0] + dx - 8, y: pos[1] + 19, fill: colour }, r.name));
    g.append(el("svg:title", {}, robotLine(r)));
    svg.append(g);
  });
  const list = document.getElementById("robots");
  list.replaceChildren(...robots.map((r) => {
    const li = el("li", { "data-robot": r.name });
    li.append(el("span", { class: "swatch", style: "background:" + colourOf(r.name) }), document.createTextNode(robotLine(r)));
    return li;
  }));
}
function robotAt(r, at) {
  const pose = r.live.pose;
  if (pose && at.has(pose.from_location) && at.has(pose.to_location)) {
    const [x1, y1] = at.get(pose.from_location), [x2, y2] = at.get(pose.to_location);
    return [x1 + (x2 - x1) * pose.fraction, y1 + (y2 - y1) * pose.fraction];
  }
  return r.live.location && at.has(r.live.location) ? at.get(r.live.location) : null;
}
function robotLine(r) {
  const l = r.live;
  let s = `${r.name} at ${l.location || "?"}`;
  if (l.running) s += `, running ${l.running.subtask_id} (${Math.round(100 * l.running.progress)} %)`;
  else s += ", idle";
  if (l.held.length) s += ", holding " + l.held.join(", ");
  if (l.vip) s += ", a VIP waits";
  return s;
}

// -- the Gantt ------------------------------------------------------------------
const ROW = 22, TOP = 26;
// the row labels' width: narrower on a phone, so the bars keep most of the chart
function labelWidth(width) { return width < 560 ? 96 : 190; }
function ganttRows() {
  // one row per task of each robot (grouped under the robot in a fleet), open tasks and the last done ones
  const rows = [];
  for (const r of [...S.robots.values()].sort((a, b) => a.name.localeCompare(b.name))) {
    const tasks = r.tasks.filter((t) => t.state !== "rejected");
    if (S.fleet) rows.push({ group: r.name });
    for (const t of tasks) rows.push({ robot: r, task: t });
  }
  return rows;
}
function renderGantt() {
  const svg = document.getElementById("gantt");
  const rows = ganttRows();
  const width = Math.max(280, svg.clientWidth || 800);
  const LABEL = labelWidth(width), chars = width < 560 ? 14 : 30;
  const body = TOP + ROW * Math.max(rows.length, 1);
  const height = body + 28; // a band below the rows for the reschedules' numbers
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.style.height = height + "px";
  svg.replaceChildren();
  const now = missionNow();
  let lo = now, hi = now + 60;
  for (const { robot, task } of rows) {
    if (!task) continue;
    lo = Math.min(lo, task.earliest_start_s); hi = Math.max(hi, task.latest_end_s);
    for (const e of (robot.schedule ? robot.schedule.entries : [])) if (e.task_id === task.id) hi = Math.max(hi, e.end_s);
  }
  if (hi <= lo) hi = lo + 60;
  const x = (t) => LABEL + ((t - lo) / (hi - lo)) * (width - LABEL - 10);
  // ticks far enough apart that their labels never touch
  const steps = [60, 120, 300, 600, 900, 1800, 3600, 7200, 14400];
  const step = steps.find((s) => ((x(lo + s) - x(lo)) >= 70)) || 28800;
  const day = S.clock ? S.clock.day_start_s : 0; // ticks on round times of day
  for (let t = Math.ceil((lo + day) / step) * step - day; t <= hi; t += step) {
    const g = el("svg:g", { class: "tick" });
    g.append(el("svg:line", { x1: x(t), x2: x(t), y1: TOP - 4, y2: body }));
    g.append(el("svg:text", { x: x(t) - 14, y: TOP - 8 }, tod(t)));
    svg.append(g);
  }
  rows.forEach((row, k) => {
    const y = TOP + k * ROW;
    if (row.group) {
      svg.append(el("svg:text", { class: "group", x: 4, y: y + 15, fill: colourOf(row.group) }, "robot " + row.group));
      return;
    }
    const { robot, task } = row;
    if (k % 2) svg.append(el("svg:rect", { class: "band", x: 0, y, width, height: ROW }));
    const label = `${task.id} · ${task.owner}`;
    svg.append(el("svg:text", { class: "row-label" + (OPEN.has(task.state) ? "" : " over"), x: 4, y: y + 15 }, label.length > chars ? label.slice(0, chars - 1) + "…" : label));
    const win = el("svg:rect", { class: "window", x: x(task.earliest_start_s), y: y + 2, width: Math.max(1, x(task.latest_end_s) - x(task.earliest_start_s)), height: ROW - 4, "data-task": task.id });
    win.append(el("svg:title", {}, `${task.id} window ${tod(task.earliest_start_s)}–${tod(task.latest_end_s)} (${task.state})`));
    svg.append(win);
    for (const p of robot.first_plans) if (p.task_id === task.id) bar(svg, "first", x, p.start_s, p.end_s, y + 3, 7, `${p.subtask_id} first planned ${tod(p.start_s)}–${tod(p.end_s)}`, task.id);
    for (const e of (robot.schedule ? robot.schedule.entries : [])) if (e.task_id === task.id && !(robot.live.running && robot.live.running.subtask_id === e.subtask_id)) bar(svg, "plan", x, e.start_s, e.end_s, y + 4, 6, `${e.subtask_id} planned ${tod(e.start_s)}–${tod(e.end_s)}`, task.id);
    for (const e of robot.executed) if (e.task_id === task.id) bar(svg, "done", x, e.start_s, e.end_s, y + 12, 7, `${e.subtask_id} done ${tod(e.start_s)}–${tod(e.end_s)}`, task.id);
    const run = robot.live.running;
    if (run && run.subtask_id.startsWith(task.id + ".")) bar(svg, "running", x, run.started_at_s, Math.max(now, run.started_at_s + 1), y + 12, 7, `${run.subtask_id} running since ${tod(run.started_at_s)}, ${Math.round(100 * run.progress)} %`, task.id);
  });
  for (const r of S.reschedules.values()) {
    if (r.t_s < lo || r.t_s > hi) continue;
    const g = el("svg:g", { class: "resched", "data-n": r.n });
    g.append(el("svg:line", { x1: x(r.t_s), x2: x(r.t_s), y1: TOP - 2, y2: body + 4 }));
    g.append(el("svg:title", {}, `#${r.n} ${tod(r.t_s)} ${r.robot}: ${r.cause}`));
    svg.append(g);
  }
  // numbers on alternate heights where they crowd, so they never overlap
  let lastX = -1e9, level = 0;
  for (const r of [...S.reschedules.values()].sort((a, b) => a.t_s - b.t_s)) {
    if (r.t_s < lo || r.t_s > hi) continue;
    const px = x(r.t_s);
    level = px - lastX < 16 ? (level + 1) % 2 : 0;
    lastX = px;
    svg.append(el("svg:text", { class: "resched-n", x: px - 3, y: body + 14 + level * 11, fill: "#7b3fb5", "font-size": 10 }, String(r.n)));
  }
  svg.append(el("svg:line", { class: "now", x1: x(now), x2: x(now), y1: TOP - 4, y2: body }));
  const causes = document.getElementById("causes");
  causes.replaceChildren(...[...S.reschedules.values()].sort((a, b) => a.n - b.n).map((r) => {
    const li = el("li", { value: r.n }, `${tod(r.t_s, true)} ${S.fleet ? r.robot + ": " : ""}${r.cause}`);
    return li;
  }));
}
function bar(svg, cls, x, s, e, y, h, title, task) {
  const r = el("svg:rect", { class: cls, x: x(s), y, width: Math.max(2, x(e) - x(s)), height: h, "data-task": task });
  r.append(el("svg:title", {}, title));
  svg.append(r);
}

// -- the task table ----------------------------------------------------------------
function renderTasks() {
  const body = document.querySelector("#tasks tbody");
  const rows = [...S.tasks.values()].sort((a, b) => (OPEN.has(b.state) - OPEN.has(a.state)) || a.id.localeCompare(b.id, undefined, { numeric: true }));
  body.replaceChildren(...rows.map((t) => {
    const tr = el("tr", { "data-task": t.id, "data-state": t.state });
    // each cell with its column's name, which a phone's narrow table shows beside the value
    const cells = [
      ["task", t.id], ["type", t.type, "", paramsText(t)], ["owner", t.owner], ["robot", t.robot || "", "robot-col"],
      ["state", null], ["priority", t.priority ?? "", "num"],
      ["window", `${tod(t.earliest_start_s)}–${tod(t.latest_end_s)}`, "num"],
      ["expected start", tod(t.expected_start_s), "num"],
      ["expected end", tod(t.expected_end_s) + (t.expected_late_s ? ` (${Math.max(1, Math.round(t.expected_late_s / 60))} min late)` : ""), "num"],
      ["reason", (t.errors || []).length ? "" : t.reason, "reason"],
    ];
    for (const [name, value, cls, more] of cells) {
      const blank = value === "" && !more && !(name === "reason" && (t.errors || []).length);
      const td = el("td", { class: [cls, blank ? "blank" : ""].filter(Boolean).join(" ") || undefined, "data-col": name });
      if (name === "state") td.append(el("span", { class: "state " + t.state }, t.state));
      else td.append(document.createTextNode(String(value)));
      if (more) td.append(el("span", { class: "params" }, more));
      if (name === "reason") for (const e of (t.errors || [])) {
        // a refusal whole: what was wrong, where in the request, and its code
        const line = el("span", { class: "fault", "data-code": e.code });
        line.append(el("code", {}, e.code), document.createTextNode(` ${e.where ? e.where + ": " : ""}${e.detail}`));
        td.append(line);
      }
      tr.append(td);
    }
    const td = el("td");
    if (OPEN.has(t.state)) {
      const b = el("button", { type: "button", class: "cancel", "data-task": t.id }, "Cancel");
      b.onclick = () => cancel(t.id, b);
      td.append(b);
    }
    tr.append(td);
    return tr;
  }));
}
function paramsText(t) {
  const params = Object.entries(t.params || {});
  return params.length ? params.map(([k, v]) => `${k}=${v}`).join(", ") : (t.state === "rejected" ? "no parameters" : "");
}
async function cancel(id, button) {
  button.disabled = true;
  const r = await api("/api/tasks/" + encodeURIComponent(id), { method: "DELETE" });
  const out = document.getElementById("submit-result");
  const body = await r.json();
  if (r.ok) { out.textContent = "cancelled " + id; out.className = "ok"; }
  else { out.textContent = "cancel refused: " + errorsText(body); out.className = "bad"; button.disabled = false; }
}

// -- the feed -------------------------------------------------------------------
function renderFeed() {
  const list = document.getElementById("feed");
  const items = [...S.feed.values()].sort((a, b) => b.n - a.n).slice(0, 150);
  list.replaceChildren(...items.map((f) => {
    const li = el("li", { "data-kind": f.kind });
    li.append(el("span", { class: "when" }, tod(f.t_s, true)));
    li.append(el("span", { class: "kind " + f.kind }, f.kind));
    li.append(document.createTextNode((S.fleet ? f.robot + ": " : "") + f.title));
    if (f.detail) li.append(el("span", { class: "why" }, "— " + f.detail));
    if (f.causes.length) li.append(el("span", { class: "causes" }, "because: " + f.causes.join("; ")));
    const gains = Object.entries(f.gains);
    if (gains.length) li.append(el("span", { class: "gains" }, "gains compared: " + gains.map(([k, g]) => `${k} → g = ${g}`).join(" · ")));
    return li;
  }));
}

// -- the peers' log lines, filtered by peer and level ----------------------------------
const RANK = { DEBUG: 10, INFO: 20, WARNING: 30, ERROR: 40, CRITICAL: 50 };
function peerOf(l) { return S.fleet ? l.robot + "/" + l.peer : l.peer; }
function renderLogs() {
  const pick = document.getElementById("log-peer"), chosen = pick.value;
  const peers = [...new Set([...S.logs.values()].map(peerOf))].sort();
  if ([...pick.options].slice(1).map((o) => o.value).join("|") !== peers.join("|")) {
    pick.replaceChildren(el("option", { value: "" }, "every peer"), ...peers.map((p) => el("option", { value: p }, p)));
    pick.value = peers.includes(chosen) ? chosen : "";
  }
  const least = RANK[document.getElementById("log-level").value] || 0;
  const lines = [...S.logs.values()].filter((l) => RANK[l.level] >= least && (!pick.value || peerOf(l) === pick.value))
    .sort((a, b) => b.n - a.n).slice(0, 200);
  document.getElementById("logs").replaceChildren(...lines.map((l) => {
    const li = el("li", { "data-peer": peerOf(l), "data-level": l.level });
    li.append(el("span", { class: "when" }, tod(l.t_s, true)), el("span", { class: "level " + l.level }, l.level),
              el("span", { class: "who" }, peerOf(l)), el("span", { class: "line" }, l.message));
    if (l.dropped) li.append(el("span", { class: "why" }, `(${l.dropped} line${l.dropped === 1 ? "" : "s"} left out before it)`));
    return li;
  }));
}

// -- the submit form ------------------------------------------------------------------
function buildForm() {
  const F = S.form;
  const type = document.getElementById("f-type");
  type.replaceChildren(...F.types.map((t) => el("option", { value: t.type }, t.type)));
  document.getElementById("people").replaceChildren(...F.people.map((p) => el("option", { value: p })));
  document.getElementById("objects").replaceChildren(...F.objects.map((o) => el("option", { value: o })));
  type.onchange = params;
  params();
  document.getElementById("submit").onsubmit = submit;
}
function params() {
  const t = S.form.types.find((x) => x.type === document.getElementById("f-type").value);
  document.getElementById("f-description").textContent = t.description;
  document.getElementById("f-priority").placeholder = String(t.priority);
  const box = document.getElementById("f-params");
  box.replaceChildren(...t.params.map((p) => {
    const label = el("label", {}, p.name + " ");
    let input;
    if (p.kind === "object") {
      input = el("input", { name: "param-" + p.name, list: "objects", value: p.default && !p.default.includes("{") ? p.default : "" });
    } else {
      input = el("select", { name: "param-" + p.name });
      const choices = p.kind === "person" ? S.form.people : S.form.locations;
      if (p.default) input.append(el("option", { value: "" }, "default: " + p.default.replace("{", "").replace("}", "")));
      for (const c of choices) input.append(el("option", { value: c }, c));
    }
    input.dataset.param = p.name;
    label.append(input);
    return label;
  }));
}
async function submit(ev) {
  ev.preventDefault();
  const out = document.getElementById("submit-result");
  const request = {
    type: document.getElementById("f-type").value,
    owner: document.getElementById("f-owner").value.trim(),
    earliest_start_s: Math.round(60 * Number(document.getElementById("f-start").value || 0)),
    latest_end_s: Math.round(60 * Number(document.getElementById("f-end").value || 0)),
    params: {},
  };
  const prio = document.getElementById("f-priority").value;
  if (prio) request.priority = Number(prio);
  for (const input of document.querySelectorAll("#f-params [data-param]")) if (input.value) request.params[input.dataset.param] = input.value;
  out.textContent = "sending…"; out.className = "";
  const r = await api("/api/tasks?from_now=true", { method: "POST", body: JSON.stringify(request) });
  const body = await r.json();
  if (r.ok) { out.textContent = "accepted " + body.task_id + (body.robot ? " (robot " + body.robot + ")" : ""); out.className = "ok"; }
  else { out.textContent = "refused: " + errorsText(body); out.className = "bad"; }
}
function errorsText(body) {
  return (body.errors || []).map((e) => `${e.detail}${e.where ? " (" + e.where + ")" : ""} [${e.code}]`).join("; ");
}

// -- start ------------------------------------------------------------------------
async function start() {
  const [layout, form] = await Promise.all([api("/api/map").then((r) => r.json()), api("/api/catalog").then((r) => r.json())]);
  S.layout = layout; S.form = form;
  buildForm();
  connect();
  setInterval(() => { renderHeader(); }, 1000);
  setInterval(schedule, 5000); // the now line and running bars move on between updates
  window.addEventListener("resize", schedule);
  for (const id of ["log-peer", "log-level"]) document.getElementById(id).onchange = renderLogs;
}
start();
