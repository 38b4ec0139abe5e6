// The room participant page (LF §II): the room from above on <canvas id="room">, the human walked by
// held arrow / WASD keys or the on-screen pad ("move" messages), the paper's human actions by keys or
// buttons ("human_action"). An action is resent with the same client_seq after a reconnect until it is
// acknowledged. Every sentence the participant reads is rebuilt from the newest state (docs/study-room.md,
// "The participant's page"); its texts are the catalogue's room.* entries, used through say(key, params).
// hrRoom.draw(canvas, geometry, view) is shared with the experimenter's view (room_watch.js).
"use strict";

// Every participant-facing text of this script is the study's catalogue entry room.<key>
// (static/messages.<lang>.json, read by participant.js's i18n; docs/study.md, "Languages"):
// {name} is a parameter, and a missing one reads as nothing.
function say(key, params) {
  const p = {};
  for (const k of Object.keys(params || {})) p[k] = params[k] === undefined || params[k] === null ? "" : params[k];
  return i18n.t("room." + key, p);
}

const hrRoom = (() => {
  const COLOURS = { red: "#d62728", green: "#2ca02c", blue: "#1f77b4", yellow: "#e6c619" };
  // each colour also has a shape and a letter (colour-blind safe): circle R, square G, triangle B, diamond Y
  const SHAPES = { red: "circle", green: "square", blue: "triangle", yellow: "diamond" };
  function symbol(ctx, colour, x, y, r, alpha) {
    if (!COLOURS[colour]) return;
    ctx.save();
    ctx.globalAlpha = alpha === undefined ? 1 : alpha;
    ctx.fillStyle = COLOURS[colour]; ctx.strokeStyle = "#1d2330"; ctx.lineWidth = Math.max(1, r / 6);
    ctx.beginPath();
    const shape = SHAPES[colour];
    if (shape === "circle") ctx.arc(x, y, r, 0, 2 * Math.PI);
    else if (shape === "square") { const a = r * 0.88; ctx.rect(x - a, y - a, 2 * a, 2 * a); }
    else if (shape === "triangle") { ctx.moveTo(x, y - r * 1.05); ctx.lineTo(x + r * 1.1, y + r * 0.85); ctx.lineTo(x - r * 1.1, y + r * 0.85); ctx.closePath(); }
    else { ctx.moveTo(x, y - r * 1.15); ctx.lineTo(x + r * 1.15, y); ctx.lineTo(x, y + r * 1.15); ctx.lineTo(x - r * 1.15, y); ctx.closePath(); }
    ctx.fill(); ctx.stroke();
    ctx.fillStyle = colour === "yellow" ? "#1d2330" : "#fff";
    ctx.font = "bold " + Math.round(r * 1.15) + "px system-ui, sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText(say("letter_" + colour), x, y + (shape === "triangle" ? r * 0.22 : r * 0.05));
    ctx.restore();
  }
  // draw(canvas, geometry, view): view = {human, robot, workspaces, trays, zone, pattern?, highlight?}
  // highlight = {kind: "box" | "trayH" | "trayR" | "zone", w, box}. Returns (and keeps as
  // canvas.hrLabels) the bounding boxes of the text labels drawn, and keeps as canvas.hrFigures
  // those of the two figures (with the object in hand), in canvas pixels. The labels lie where no
  // figure stands (docs/study-room.md, "The participant's page"): a workspace's name beside its
  // row of boxes (the figures stand in front of the boxes), a compartment's on the table between
  // its two trays (nobody stands on the table), the trays' names, "table" and the table area's
  // outside the table area, a figure's reach away from it.
  // Sizes follow the canvas (metres times the scale), so a canvas drawn at devicePixelRatio is sharp.
  function draw(canvas, g, v) {
    const ctx = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height;
    ctx.clearRect(0, 0, W, H);
    const labels = [], figures = [];
    canvas.hrLabels = labels;
    canvas.hrFigures = figures;
    if (!g || !g.width) return labels;
    const s = Math.min(W / g.width, H / g.height);
    const u = Math.max(1, s / 50);  // one line-width unit: 1 px on an 860 px wide canvas
    const X = (x) => x * s, Y = (y) => H - y * s;
    const rect = (r, fill, stroke, dash, lw) => {
      ctx.save(); if (dash) ctx.setLineDash(dash.map((d) => d * u));
      if (fill) { ctx.fillStyle = fill; ctx.fillRect(X(r[0]), Y(r[3]), (r[2] - r[0]) * s, (r[3] - r[1]) * s); }
      if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = (lw || 2) * u; ctx.strokeRect(X(r[0]), Y(r[3]), (r[2] - r[0]) * s, (r[3] - r[1]) * s); }
      ctx.restore();
    };
    const fontPx = Math.max(11, Math.round(0.27 * s));
    const label = (text, x, y, align, colour, bold) => {  // x, y in canvas pixels
      ctx.save();
      ctx.font = (bold ? "bold " : "") + fontPx + "px system-ui, sans-serif"; ctx.textAlign = align || "center"; ctx.textBaseline = "middle";
      ctx.fillStyle = colour || "#1d2330";
      ctx.fillText(text, x, y);
      const w = ctx.measureText(text).width;
      const x0 = align === "left" ? x : align === "right" ? x - w : x - w / 2;
      labels.push({ text, x0, y0: y - fontPx / 2, x1: x0 + w, y1: y + fontPx / 2 });
      ctx.restore();
    };
    const hl = v.highlight || null;
    const glow = (r) => {  // a thick dark frame with a light halo: visible whatever the colours
      rect(r, null, "rgba(255,255,255,.9)", null, 8);
      rect(r, null, "#1d2330", [5, 3], 3.5);
    };
    const zoneFill = v.zone === "human" ? "rgba(59,123,224,.10)" : v.zone === "robot" ? "rgba(120,120,120,.16)" : null;
    rect(g.zone, zoneFill, "#7d869a", [6, 5]);
    if (hl && hl.kind === "zone") glow(g.zone);
    rect(g.table, "#c8a878", "#8b6b3e");
    // the compartments as large as the table allows: 0.58 m wide (0.6 m apart), 0.44 m high
    const hw = 0.29, hh = 0.22;
    const front = v.human && v.human.at_table ? v.human.front : null;
    for (const [tray, fill] of [["H", "#dfe9fb"], ["R", "#ececec"]]) {
      g.trays[tray].forEach((p, w) => {
        const box = [p[0] - hw, p[1] - hh, p[0] + hw, p[1] + hh];
        const mine = tray === "H" && front === w;
        rect(box, fill, mine ? "#2357c6" : "#8b8b8b", null, mine ? 3 : 1.5);
        const c = v.trays && v.trays[tray] ? v.trays[tray][w] : null;
        if (c) symbol(ctx, c, X(p[0]), Y(p[1]), 0.17 * s);
        if (hl && hl.kind === "tray" + tray && hl.w === w) glow(box);
      });
    }
    // one name per compartment pair, on the table between your compartment and the robot's
    const midY = (g.trays.H[0][1] + g.trays.R[0][1]) / 2;
    g.trays.H.forEach((p, w) => label(say("ws", { n: w + 1 }), X(p[0]), Y(midY), "center", front === w ? "#2357c6" : "#3a2c17", true));
    // the trays' names, "table" and the table area's: a figure's reach (its radius, and the object
    // in hand) away from the table area, where a figure standing in it never covers them; a dotted
    // line leads to what each one names
    const reach = (g.radius || 0.3) + 0.21;
    const lead = (x0, x1, y) => {
      ctx.save(); ctx.strokeStyle = "#8c8574"; ctx.lineWidth = u; ctx.setLineDash([2 * u, 3 * u]);
      ctx.beginPath(); ctx.moveTo(x0, y); ctx.lineTo(x1, y); ctx.stroke(); ctx.restore();
    };
    const left = X(g.zone[0] - (g.radius || 0.3)) - 4 * u;
    const trayX0 = X(Math.min(...g.trays.H.map((p) => p[0])) - hw);
    for (const [key, y, to, colour] of [["label_your_tray", g.trays.H[0][1], trayX0, "#1d2330"],
      ["label_table", midY, X(g.table[0]), "#4a3a22"], ["label_robot_tray", g.trays.R[0][1], trayX0, "#1d2330"]]) {
      label(say(key), left, Y(y), "right", colour);
      lead(left + 3 * u, to - 2 * u, Y(y));
    }
    const right = X(g.zone[2] + reach) + 4 * u;
    label(say("label_zone"), right, Y(midY), "left", "#5b6475");
    lead(X(g.zone[2]) + 2 * u, right - 3 * u, Y(midY));
    const bs = 0.52;
    g.boxes.forEach((row, w) => {
      row.forEach((p, k) => {
        const c = v.workspaces ? v.workspaces[w][k] : null;
        const box = [p[0] - bs / 2, p[1] - bs / 2, p[0] + bs / 2, p[1] + bs / 2];
        rect(box, "#fff", "#555", null, 1.5);
        if (c) symbol(ctx, c, X(p[0]), Y(p[1]), 0.19 * s);
        else if (v.pattern) symbol(ctx, v.pattern[w][k], X(p[0]), Y(p[1]), 0.19 * s, 0.6);  // the pattern, while it is shown
        if (hl && hl.kind === "box" && hl.w === w && hl.box === k) glow(box);
      });
      // beside the row, on the side away from the middle (the figures stand in front of the boxes)
      const xs = row.map((p) => p[0]), lo = Math.min(...xs), hi = Math.max(...xs);
      const onLeft = (lo + hi) / 2 < g.width / 2;
      // (on the right, past the object in the hand of a figure at the last box)
      label(say("ws", { n: w + 1 }), onLeft ? X(lo - bs / 2) - 8 * u : X(hi + reach) + 4 * u, Y(row[0][1]), onLeft ? "right" : "left", "#1d2330", true);
    });
    const r = (g.radius || 0.3) * s;
    const agentText = (text, x, y, px) => {  // smaller type when a language's word is longer than the figure
      ctx.save(); ctx.font = "bold " + px + "px system-ui, sans-serif";
      const w = ctx.measureText(text).width, fit = 1.8 * r;
      if (w > fit) ctx.font = "bold " + Math.max(6, Math.floor((px * fit) / w)) + "px system-ui, sans-serif";
      ctx.fillStyle = "#fff"; ctx.textAlign = "center"; ctx.textBaseline = "middle"; ctx.fillText(text, x, y, fit); ctx.restore();
    };
    const figure = (who, x, y, colour) => {  // its box: the body and the object in hand
      const box = { who, x0: x - r, y0: y - r, x1: x + r, y1: y + r };
      if (colour) {
        const q = 0.17 * s * 1.2;
        box.x1 = Math.max(box.x1, x + r + q); box.y0 = Math.min(box.y0, y - r - q);
        symbol(ctx, colour, x + r, y - r, 0.17 * s);
      }
      figures.push(box);
    };
    if (v.robot) {
      const x = X(v.robot.x), y = Y(v.robot.y);
      ctx.fillStyle = "#555a66"; ctx.fillRect(x - r, y - r, 2 * r, 2 * r);
      agentText(say("label_robot"), x, y, Math.max(8, Math.round(r * 0.6)));
      figure("robot", x, y, v.robot.colour);
    }
    if (v.human) {
      const x = X(v.human.x), y = Y(v.human.y);
      ctx.fillStyle = "#2f6fd6"; ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
      agentText(say("label_you"), x, y, Math.max(9, Math.round(r * 0.72)));
      figure("human", x, y, v.human.holding ? v.human.holding.colour : null);
    }
    return labels;
  }
  return { draw, symbol, COLOURS, SHAPES };
})();

(() => {
  if (!document.getElementById("game") || document.body.dataset.watch) return;  // not the participant page
  let ws = null, url = null, finished = false, retry = 500;
  let state = null, prev = null, gotAt = 0, interval = 100;  // the newest two states, for interpolation
  let errorSig = null;  // the state an error was about: it is cleared once that changes
  let readySent = false;  // "I am ready" pressed (the ready message is pending until acknowledged)
  let seq = Number(sessionStorage.getItem("hrclab-room-seq") || 0);
  const pending = new Map();  // client_seq -> unacknowledged human_action
  const held = new Set();
  let lastMove = "0,0", dirty = true;
  const $ = (id) => document.getElementById(id);
  const canvas = $("room");
  const DIRS = { arrowleft: [-1, 0], a: [-1, 0], arrowright: [1, 0], d: [1, 0], arrowup: [0, 1], w: [0, 1], arrowdown: [0, -1], s: [0, -1] };
  const ACTS = { 1: ["take_table", "red"], 2: ["take_table", "green"], 3: ["take_table", "blue"], 4: ["take_table", "yellow"],
    t: ["take_tray"], f: ["take_robot_tray"], e: ["assign_robot"], " ": ["place"], enter: ["place"], q: ["drop"] };
  const colourWord = (c) => say("colour_" + c), letter = (c) => say("letter_" + c);
  const wsName = (w) => say("ws", { n: w + 1 });

  function nextSeq() { seq += 1; sessionStorage.setItem("hrclab-room-seq", String(seq)); return seq; }
  function sendRaw(m) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(m)); }
  // no walking before the start (the ready button) and while the pattern is shown
  const memorising = () => !state || state.turn === "memorise" || state.turn === "ready";
  function sendMove(force) {
    let dx = 0, dy = 0;
    if (!memorising()) for (const k of held) { dx += DIRS[k][0]; dy += DIRS[k][1]; }  // no walking while the pattern is shown
    dx = Math.max(-1, Math.min(1, dx)); dy = Math.max(-1, Math.min(1, dy));
    const key = dx + "," + dy;
    if (key === lastMove && !force) return;
    lastMove = key;
    sendRaw({ type: "move", dx, dy, client_seq: nextSeq() });
  }
  function act(action, colour) {
    if (!state || finished || state.turn === "ready") return;
    const m = { type: "human_action", action, client_seq: nextSeq() };
    if (colour) m.colour = colour;
    pending.set(m.client_seq, m);
    showError(null);
    sendRaw(m);
  }
  const humanSig = (s) => s ? [s.human.at_table, s.human.front, JSON.stringify(s.human.holding), s.human.busy, s.turn].join("|") : "";
  function showError(text) {
    $("error").textContent = text || "";
    errorSig = text ? humanSig(state) : null;
  }
  function errorText(m) {
    const p = m.params || {};
    const q = { ws: p.w !== undefined && p.w !== null ? wsName(p.w) : "", colour: p.colour ? colourWord(p.colour) : "",
      tray_colour: p.tray_colour ? colourWord(p.tray_colour) : "" };
    switch (m.code) {
      case undefined: case null: return m.reason;  // the study server's own messages (docs/study.md) are plain already
      case "tray_empty": return say(p.tray === "R" ? "err_tray_empty_r" : "err_tray_empty_h", q);
      case "ws_busy": return say(p.who === "you" ? "err_ws_busy_you" : "err_ws_busy", q);
      case "bad_message": case "simulated": return say("err_page");
      default: return i18n.has("room.err_" + m.code) ? say("err_" + m.code, q) : say("err_not_allowed");
    }
  }

  // ---- what the robot is doing: a sentence, a highlight and (over 5 s) a progress bar --------------
  function robotLine(d) {
    if (!d) return { text: "", hl: null };
    const q = { ws: d.w !== null && d.w !== undefined ? wsName(d.w) : "", colour: d.colour ? colourWord(d.colour) : "", letter: d.colour ? letter(d.colour) : "" };
    switch (d.action) {
      case "assign": return { text: say("robot_assign", q), hl: { kind: "trayH", w: d.w } };
      case "place": return { text: say(!d.colour ? "robot_place_nocolour" : d.source === "H" ? "robot_place_from_you" : "robot_place", q), hl: { kind: "box", w: d.w, box: d.box } };
      case "fix_workspace": return { text: say("robot_fix_workspace", q), hl: { kind: "box", w: d.w, box: d.box } };
      case "return": return { text: say("robot_return", q), hl: null };
      case "fix_tray": return { text: say("robot_fix_tray", q), hl: { kind: "trayR", w: d.w } };
      case "to_table": return { text: say("robot_to_table"), hl: null };
      case "away": return { text: say("robot_away"), hl: null };
      case "wait_zone": return { text: say("robot_wait_zone"), hl: { kind: "zone" } };
      default: return { text: say("robot_wait"), hl: null };
    }
  }
  function youLine(s) {
    const h = s.human, bits = [];
    if (s.turn === "ready") return [say("you_ready")];
    if (s.turn === "memorise") return [say("you_memorise")];
    if (h.busy) return [say(h.in_visit || !h.at_table ? "you_busy" : "you_working")];
    if (h.holding) {
      const c = { colour: colourWord(h.holding.colour), letter: letter(h.holding.colour), ws: h.holding.w !== null && h.holding.w !== undefined ? wsName(h.holding.w) : "" };
      bits.push(say(h.holding.source === "table" ? "you_hold_table" : h.holding.source === "H" ? "you_hold_tray" : "you_hold_robot_tray", c));
    }
    if (h.at_table) {
      bits.unshift(say("you_at_table", { ws: wsName(h.front) }));
      if (!h.holding) bits.push(say(h.in_visit ? "hint_stay" : "hint_take"));
      else bits.push(say(h.holding.source === "table" ? "hint_hold" : "hint_hold_tray", { ws: wsName(h.holding.source === "table" ? h.front : h.holding.w) }));
    } else bits.push(say(s.zone === "robot" ? "you_blocked" : "you_away"));
    return bits;
  }
  function renderText() {
    const s = state;
    const turn = $("turn");
    turn.dataset.turn = s.turn;
    if (s.turn === "ready") turn.textContent = say(readySent ? "ready_starting" : "turn_ready");
    else if (s.turn === "memorise") turn.textContent = say("turn_memorise", { s: Math.ceil(s.pattern_left || 0) });
    else if (s.turn === "play") turn.textContent = say("turn_play");
    else if (s.turn === "done") turn.textContent = say("turn_done");
    const pat = $("pattern");
    if (s.pattern) {
      pat.classList.remove("hidden");
      pat.textContent = s.pattern.map((row, w) => say("pattern_row", { ws: wsName(w), colours: row.map((c) => colourWord(c) + " (" + letter(c) + ")").join(", ") })).join("  \u00b7  ");
    } else { pat.classList.add("hidden"); pat.textContent = ""; }
    const rl = s.turn === "ready" ? { text: say("robot_wait_ready"), hl: null }
      : s.turn === "memorise" ? { text: say("robot_wait_pattern"), hl: null } : robotLine(s.robot && s.robot.doing);
    $("robot-say").textContent = rl.text;
    $("robot-say").dataset.action = s.turn === "play" && s.robot && s.robot.doing ? s.robot.doing.action : "";
    const you = youLine(s).join(" ");
    $("room-status").textContent = you;
    canvas.setAttribute("aria-label", say("canvas_label", { robot: rl.text, you }));
    if (errorSig !== null && errorSig !== humanSig(s)) showError(null);  // no sentence outlives its state
    for (const b of document.querySelectorAll("[data-take]")) {
      const c = b.dataset.take, n = s.stock ? s.stock[c] || 0 : 0;
      b.querySelector(".take-label").textContent = say("take_button", { colour: colourWord(c), letter: letter(c), n });
    }
    for (const b of document.querySelectorAll("#pad [data-dir]")) b.disabled = s.turn === "memorise" || s.turn === "ready";
    for (const b of document.querySelectorAll("#actions [data-action]")) b.disabled = s.turn === "ready";  // nothing to do before the start
    showReady(s);
    progress();
  }
  // ---- the start: the room's clock (and the pattern) starts when the participant says so ----------
  function showReady(s) {
    const box = $("ready-box"), wasHidden = box.classList.contains("hidden");
    if (s.turn !== "ready" || readySent) { box.classList.add("hidden"); return; }  // started (a reconnect: never again)
    $("ready-note").textContent = say("ready_note", { s: s.pattern_show_s === undefined ? "" : s.pattern_show_s });
    box.classList.remove("hidden");
    if (wasHidden) $("ready").focus();
  }
  function ready() {
    if (readySent || !state || state.turn !== "ready") return;
    readySent = true;
    const m = { type: "ready", client_seq: nextSeq() };
    pending.set(m.client_seq, m);  // resent on a reconnect until acknowledged: never pressed twice
    sendRaw(m);
    const intro = document.querySelector("details.intro");
    if (intro) intro.open = false;  // the pattern and the room in view
    renderText();
    canvas.scrollIntoView({ block: "center" });
    canvas.focus({ preventScroll: true });
  }
  function progress() {  // real seconds, counted down between states
    const d = state && state.turn === "play" && state.robot && state.robot.doing;
    const box = $("robot-progress");
    if (!d || d.left_s === undefined || !(d.total_s > 5) || finished) { box.classList.add("hidden"); return; }
    const left = Math.max(0, d.left_s - (performance.now() - gotAt) / 1000);
    box.classList.remove("hidden");
    $("robot-bar").style.width = (100 * (1 - left / d.total_s)).toFixed(1) + "%";
    $("robot-left").textContent = say("robot_left", { s: Math.ceil(left) });
  }

  // ---- drawing: interpolated between the two newest states, never past the newest ---------------
  function lerpAgent(a, b, f, still) {
    if (!a || still || Math.hypot(b.x - a.x, b.y - a.y) > 1.5) return { x: b.x, y: b.y };  // a jump (a resume): no glide
    return { x: a.x + (b.x - a.x) * f, y: a.y + (b.y - a.y) * f };
  }
  function fitCanvas() {  // the backing store at the display's pixel density (sharp on any screen)
    const dpr = window.devicePixelRatio || 1;
    const w = Math.round(canvas.clientWidth * dpr), h = Math.round(canvas.clientHeight * dpr);
    if (w > 0 && h > 0 && (canvas.width !== w || canvas.height !== h)) { canvas.width = w; canvas.height = h; dirty = true; }
  }
  function frame() {
    fitCanvas();
    if (state) {
      const f = Math.min(1, (performance.now() - gotAt) / interval);
      if (dirty || f < 1) {
        const still = state.turn !== "play";  // the human does not walk before the start or while the pattern is shown
        const h = { ...state.human, ...lerpAgent(prev && prev.human, state.human, f, still) };
        const d = state.robot && state.robot.doing;
        const carries = d && d.colour && (d.action === "place" || d.action === "return" || d.action === "assign" || d.action === "fix_tray");
        const r = { ...state.robot, ...lerpAgent(prev && prev.robot, state.robot, f, false), colour: carries ? d.colour : null };
        hrRoom.draw(canvas, state.geometry, { ...state, human: h, robot: r, highlight: robotLine(d).hl });
        // what was drawn, between which states (read by the browser tests)
        canvas.hrFrame = { x: h.x, y: h.y, f, from: prev ? { x: prev.human.x, y: prev.human.y } : null, to: { x: state.human.x, y: state.human.y } };
        dirty = f < 1;
      }
      progress();
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);

  function onState(m) {
    const now = performance.now();
    if (state) interval = Math.max(40, Math.min(400, now - gotAt));
    const wasMemorising = memorising();
    prev = state; state = m; gotAt = now; dirty = true;
    seq = Math.max(seq, m.last_client_seq || 0);
    if (wasMemorising && !memorising()) sendMove(true);  // keys held while the pattern was shown walk now
    renderText();
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => {  // the held keys again (none before the start: the server would refuse them)
      retry = 500; for (const m of pending.values()) sendRaw(m); if (!memorising()) sendMove(true);
    };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") onState(m);
      else if (m.type === "ack") pending.delete(m.client_seq);
      else if (m.type === "error") {
        showError(errorText(m));
        // an error naming a client_seq refuses that action; one without (the server could not
        // store it: a full disk, close 4507) keeps every unacknowledged action for the resend on
        // reconnect, as the Camelot page keeps its pending one
        const cs = m.client_seq; if (cs !== undefined && cs !== null) pending.delete(cs);
      }
      else if (m.type === "done") {
        finished = true;
        $("done").classList.remove("hidden");
        $("done").textContent = say(m.completed ? "done_completed" : "done_time_up");
        $("turn").textContent = say("turn_done"); $("turn").dataset.turn = "done";
        $("robot-progress").classList.add("hidden");
        $("controls").classList.add("hidden");
      }
    };
    ws.onclose = (ev) => {
      if (finished || [4403, 4409, 4410, 4001].includes(ev.code)) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  document.addEventListener("hrclab:start", (ev) => {
    url = ev.detail.url; $("turn").textContent = say("turn_connecting"); connect(); canvas.focus();
  });
  document.addEventListener("keydown", (ev) => {
    if (ev.target && /INPUT|TEXTAREA|SELECT/.test(ev.target.tagName)) return;
    const k = ev.key.toLowerCase();
    if (ev.target && ev.target.tagName === "BUTTON" && (k === " " || k === "enter")) return;  // the button's own action
    if (DIRS[k]) { ev.preventDefault(); if (!held.has(k)) { held.add(k); sendMove(false); } return; }
    if (ev.repeat || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const a = ACTS[k];
    if (a) { ev.preventDefault(); act(a[0], a[1]); }
  });
  document.addEventListener("keyup", (ev) => {
    const k = ev.key.toLowerCase();
    if (DIRS[k]) { held.delete(k); sendMove(false); }
  });
  window.addEventListener("blur", () => { held.clear(); sendMove(false); });

  // ---- on-screen controls (touch, mouse, and Tab + Enter): the pad walks while pressed ------------
  const PAD = { up: "arrowup", down: "arrowdown", left: "arrowleft", right: "arrowright" };
  const TAP_MS = 300;
  for (const b of document.querySelectorAll("#pad [data-dir]")) {
    const key = PAD[b.dataset.dir];
    let downAt = 0, timer = null;
    const release = () => { timer = null; if (held.delete(key)) sendMove(false); b.classList.remove("pressed"); };
    const up = () => {  // a tap walks a short step: the press lasts at least TAP_MS
      if (!b.classList.contains("pressed") || timer) return;
      timer = setTimeout(release, Math.max(0, TAP_MS - (performance.now() - downAt)));
    };
    b.addEventListener("pointerdown", (ev) => {
      ev.preventDefault();
      if (b.setPointerCapture) { try { b.setPointerCapture(ev.pointerId); } catch (e) { /* a synthetic pointer */ } }
      if (timer) { clearTimeout(timer); timer = null; }
      downAt = performance.now(); held.add(key); b.classList.add("pressed"); sendMove(false);
    });
    for (const name of ["pointerup", "pointercancel", "lostpointercapture"]) b.addEventListener(name, up);
    b.addEventListener("contextmenu", (ev) => ev.preventDefault());
    b.addEventListener("click", (ev) => {  // a keyboard press of the button (no pointer): a short step
      if (ev.detail !== 0) return;
      held.add(key); sendMove(false); setTimeout(release, TAP_MS);
    });
  }
  $("ready").textContent = say("ready_button");
  $("ready").addEventListener("click", ready);
  for (const b of document.querySelectorAll("#actions [data-action]")) {
    b.addEventListener("click", () => act(b.dataset.action, b.dataset.take));
  }
})();
