// The room participant page (LF §II): the room from above on <canvas id="room">, the human walked by
// held arrow / WASD keys ("move" messages), the paper's human actions by keys ("human_action").
// An action is resent with the same client_seq after a reconnect until it is acknowledged.
// hrRoom.draw(canvas, geometry, view) is shared with the experimenter's view (room_watch.js).
"use strict";
const hrRoom = (() => {
  const COLOURS = { red: "#d62728", green: "#2ca02c", blue: "#1f77b4", yellow: "#e6c619" };
  function draw(canvas, g, v) {
    const ctx = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height;
    ctx.clearRect(0, 0, W, H);
    if (!g || !g.width) return;
    const s = Math.min(W / g.width, H / g.height);
    const X = (x) => x * s, Y = (y) => H - y * s;
    const rect = (r, fill, stroke, dash) => {
      ctx.save(); if (dash) ctx.setLineDash(dash);
      if (fill) { ctx.fillStyle = fill; ctx.fillRect(X(r[0]), Y(r[3]), (r[2] - r[0]) * s, (r[3] - r[1]) * s); }
      if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 2; ctx.strokeRect(X(r[0]), Y(r[3]), (r[2] - r[0]) * s, (r[3] - r[1]) * s); }
      ctx.restore();
    };
    const zoneFill = v.zone === "human" ? "rgba(59,123,224,.10)" : v.zone === "robot" ? "rgba(120,120,120,.14)" : null;
    rect(g.zone, zoneFill, "#9aa3b5", [6, 5]);
    rect(g.table, "#c8a878", "#8b6b3e");
    ctx.font = Math.round(0.28 * s) + "px system-ui, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    const half = 0.22;
    for (const [tray, fill] of [["H", "#dfe9fb"], ["R", "#e7e7e7"]]) {
      g.trays[tray].forEach((p, w) => {
        const front = tray === "H" && v.human && v.human.at_table && v.human.front === w;
        rect([p[0] - half, p[1] - 0.12, p[0] + half, p[1] + 0.12], fill, front ? "#2357c6" : "#8b8b8b");
        const c = v.trays && v.trays[tray] ? v.trays[tray][w] : null;
        if (c) { ctx.fillStyle = COLOURS[c]; ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 0.09 * s, 0, 7); ctx.fill(); }
      });
    }
    ctx.fillStyle = "#333";
    g.trays.H.forEach((p, w) => ctx.fillText("W" + (w + 1), X(p[0]), Y(p[1] + 0.36)));
    ctx.fillText("your tray", X(g.table[0] - 0.55), Y(g.trays.H[0][1]));
    ctx.fillText("robot's tray", X(g.table[0] - 0.65), Y(g.trays.R[0][1]));
    const bs = 0.42;
    g.boxes.forEach((row, w) => {
      row.forEach((p, k) => {
        const c = v.workspaces ? v.workspaces[w][k] : null;
        rect([p[0] - bs / 2, p[1] - bs / 2, p[0] + bs / 2, p[1] + bs / 2], c ? COLOURS[c] : "#fff", "#555");
        if (!c && v.pattern) { // the pattern, while it is shown
          ctx.fillStyle = COLOURS[v.pattern[w][k]]; ctx.globalAlpha = 0.55;
          ctx.fillRect(X(p[0] - bs / 4), Y(p[1] + bs / 4), bs / 2 * s, bs / 2 * s); ctx.globalAlpha = 1;
        }
      });
      const p0 = row[0], p1 = row[row.length - 1];
      const up = p0[1] > g.height / 2 ? -0.5 : 0.5;
      ctx.fillStyle = "#333"; ctx.fillText("W" + (w + 1), X((p0[0] + p1[0]) / 2), Y(p0[1] + up));
    });
    const r = (g.radius || 0.3) * s;
    if (v.robot) {
      ctx.fillStyle = "#6b6f7a"; ctx.fillRect(X(v.robot.x) - r, Y(v.robot.y) - r, 2 * r, 2 * r);
      ctx.fillStyle = "#fff"; ctx.fillText("R", X(v.robot.x), Y(v.robot.y));
    }
    if (v.human) {
      ctx.fillStyle = "#3b7be0"; ctx.beginPath(); ctx.arc(X(v.human.x), Y(v.human.y), r, 0, 7); ctx.fill();
      if (v.human.holding) {
        ctx.strokeStyle = COLOURS[v.human.holding.colour]; ctx.lineWidth = 5;
        ctx.beginPath(); ctx.arc(X(v.human.x), Y(v.human.y), r + 3, 0, 7); ctx.stroke();
      }
      ctx.fillStyle = "#fff"; ctx.fillText("H", X(v.human.x), Y(v.human.y));
    }
  }
  return { draw, COLOURS };
})();

(() => {
  if (!document.getElementById("game") || document.body.dataset.watch) return;  // not the participant page
  let ws = null, url = null, state = null, finished = false, retry = 500;
  let seq = Number(sessionStorage.getItem("hrclab-room-seq") || 0);
  const pending = new Map();  // client_seq -> unacknowledged human_action
  const held = new Set();
  let lastMove = "0,0";
  const $ = (id) => document.getElementById(id);
  const canvas = $("room");
  const DIRS = { arrowleft: [-1, 0], a: [-1, 0], arrowright: [1, 0], d: [1, 0], arrowup: [0, 1], w: [0, 1], arrowdown: [0, -1], s: [0, -1] };
  const ACTS = { 1: ["take_table", "red"], 2: ["take_table", "green"], 3: ["take_table", "blue"], 4: ["take_table", "yellow"],
    t: ["take_tray"], f: ["take_robot_tray"], e: ["assign_robot"], " ": ["place"], enter: ["place"], q: ["drop"] };

  function nextSeq() { seq += 1; sessionStorage.setItem("hrclab-room-seq", String(seq)); return seq; }
  function sendRaw(m) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(m)); }
  function sendMove(force) {
    let dx = 0, dy = 0;
    for (const k of held) { dx += DIRS[k][0]; dy += DIRS[k][1]; }
    dx = Math.max(-1, Math.min(1, dx)); dy = Math.max(-1, Math.min(1, dy));
    const key = dx + "," + dy;
    if (key === lastMove && !force) return;
    lastMove = key;
    sendRaw({ type: "move", dx, dy, client_seq: nextSeq() });
  }
  function act(action, colour) {
    if (!state || finished) return;
    const m = { type: "human_action", action, client_seq: nextSeq() };
    if (colour) m.colour = colour;
    pending.set(m.client_seq, m);
    $("error").textContent = "";
    sendRaw(m);
  }
  function render() {
    if (!state) return;
    hrRoom.draw(canvas, state.geometry, state);
    const turn = $("turn");
    turn.dataset.turn = state.turn;
    if (state.turn === "memorise") turn.textContent = "Memorise the pattern: " + Math.ceil(state.pattern_left || 0) + " s left";
    else if (state.turn === "play") turn.textContent = "Play: fill the boxes with the robot";
    else if (state.turn === "done") turn.textContent = "Done";
    const pat = $("pattern");
    if (state.pattern) {
      pat.classList.remove("hidden");
      pat.textContent = state.pattern.map((row, w) => "W" + (w + 1) + ": " + row.join(", ")).join("  |  ");
    } else { pat.classList.add("hidden"); pat.textContent = ""; }
    const h = state.human, bits = [];
    if (h.holding) bits.push("holding a " + h.holding.colour + " object" + (h.holding.source === "table" ? "" : " from " + (h.holding.source === "H" ? "your" : "the robot's") + " tray W" + (h.holding.w + 1)));
    bits.push(h.busy ? "busy (an action is under way)" : h.at_table ? "at the table, in front of W" + (h.front + 1) : "walking");
    if (state.zone === "robot") bits.push("the robot is at the table");
    bits.push("model time " + state.t.toFixed(1) + " s");
    $("room-status").textContent = bits.join(" \u00b7 ");
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => { retry = 500; for (const m of pending.values()) sendRaw(m); sendMove(true); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") { state = m; seq = Math.max(seq, m.last_client_seq || 0); render(); }
      else if (m.type === "ack") pending.delete(m.client_seq);
      else if (m.type === "error") {
        $("error").textContent = m.reason;
        // an error naming a client_seq refuses that action; one without (the server could not
        // store it: a full disk, close 4507) keeps every unacknowledged action for the resend on
        // reconnect, as the Camelot page keeps its pending one
        const cs = m.client_seq; if (cs !== undefined && cs !== null) pending.delete(cs);
      }
      else if (m.type === "done") {
        finished = true;
        $("done").classList.remove("hidden");
        $("done").textContent = "Done, thank you! " + (m.completed ? "All boxes are filled" : "The time is up") + " after " + (m.total_time || 0).toFixed(1) + " s of task time.";
        $("turn").textContent = "Done"; $("turn").dataset.turn = "done";
      }
    };
    ws.onclose = (ev) => {
      if (finished || [4403, 4409, 4410, 4001].includes(ev.code)) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  document.addEventListener("hrclab:start", (ev) => { url = ev.detail.url; connect(); canvas.focus(); });
  document.addEventListener("keydown", (ev) => {
    if (ev.target && /INPUT|TEXTAREA/.test(ev.target.tagName)) return;
    const k = ev.key.toLowerCase();
    if (DIRS[k]) { ev.preventDefault(); if (!held.has(k)) { held.add(k); sendMove(false); } return; }
    if (ev.repeat) return;
    const a = ACTS[k];
    if (a) { ev.preventDefault(); act(a[0], a[1]); }
  });
  document.addEventListener("keyup", (ev) => {
    const k = ev.key.toLowerCase();
    if (DIRS[k]) { held.delete(k); sendMove(false); }
  });
  window.addEventListener("blur", () => { held.clear(); sendMove(false); });
})();
