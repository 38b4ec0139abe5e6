// The experimenter's live view of one room session: /static/room_watch.html?session=<id>.
// Polls GET /api/sessions/<id>?after=<seq> (experimenter cookie) and draws the stored events:
// positions, the room's boxes and trays, the actions, and the robot's beliefs (belief events).
"use strict";
// the drawing's labels (room.js's say) are the catalogue's English room.* entries: this page has no
// participant.js, so it reads the English catalogue file itself (the experimenter's page is English)
const i18n = {
  messages: {},
  t(key, params) {
    const s = this.messages[key];
    if (s === undefined) return key;
    return s.replace(/\{([a-z_]+)\}/g, (m, k) => (params && params[k] !== undefined ? String(params[k]) : m));
  },
  has(key) { return Object.prototype.hasOwnProperty.call(this.messages, key); },
};
(() => {
  const $ = (id) => document.getElementById(id);
  const sid = new URLSearchParams(location.search).get("session") || "";
  let after = 0, geometry = null, pattern = null;
  const view = { human: null, robot: null, workspaces: null, trays: null, zone: null };
  function bars(canvas, probs, values) {
    const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    ctx.clearRect(0, 0, W, H);
    const n = probs.length, bw = (W - 20) / n;
    ctx.font = "10px system-ui"; ctx.textAlign = "center";
    probs.forEach((p, i) => {
      ctx.fillStyle = "#3b7be0"; ctx.fillRect(10 + i * bw + 2, H - 16 - p * (H - 26), bw - 4, p * (H - 26));
      ctx.fillStyle = "#333"; ctx.fillText(values[i].toFixed(1), 10 + i * bw + bw / 2, H - 4);
    });
  }
  function grid(n) { return Array.from({ length: n }, (_, i) => i / (n - 1)); }
  function mean(p) { const v = grid(p.length); return p.reduce((s, x, i) => s + x * v[i], 0); }
  function apply(e) {
    const d = e.data;
    if (e.kind === "layout") { geometry = d.geometry; pattern = d.config && d.config.pattern; view.workspaces = d.initial.boxes; }
    else if (e.kind === "position") {
      view.human = { x: d.human[0], y: d.human[1] }; view.robot = { x: d.robot[0], y: d.robot[1] };
      if (d.rec && d.rec.boxes) view.workspaces = d.rec.boxes;
      if (d.rec && d.rec.trays) view.trays = d.rec.trays;
      $("watch-status").textContent = "model time " + d.t.toFixed(1) + " s";
      if (d.speed) {  // the robot's estimate of the human's speed factor (1 = nominal)
        $("speed-est").textContent = d.speed.factor.toFixed(2) + " [" + d.speed.interval[0].toFixed(2) + ", " + d.speed.interval[1].toFixed(2) + "]";
        $("speed-plan").textContent = d.speed.planning_factor.toFixed(2) + " (" + d.speed.n + " observations)";
      }
    } else if (e.kind === "belief") {
      bars($("belief-pf-plot"), d.p_follow, grid(d.p_follow.length)); bars($("belief-pe-plot"), d.p_error, grid(d.p_error.length));
      $("belief-pf").textContent = mean(d.p_follow).toFixed(3); $("belief-pe").textContent = mean(d.p_error).toFixed(3);
    } else if (e.kind === "plan") {
      $("plan-info").textContent = "plan " + d.plans + (d.human_tasks ? ": human tasks " + d.human_tasks.join(" ") + "; robot order " + (d.robot_order || []).join(" ") : " (none)");
    } else if (e.kind === "human_action" || e.kind === "robot_action" || e.kind === "done") {
      const li = document.createElement("li");
      li.textContent = e.kind === "done" ? "done: " + (d.completed ? "completed" : "not completed") + " at " + d.total_time.toFixed(1) + " s"
        : (e.kind === "human_action" ? "human " + d.action + (d.move ? " " + d.move.label + " " + d.move.colour + (d.wrong ? " (wrong)" : "") : d.holding ? " " + d.holding.colour : "")
          : "robot " + d.label + " (" + d.action + ")") + " at " + d.t.toFixed(1) + " s";
      $("actions-log").prepend(li);
    }
  }
  async function poll() {
    try {
      const s = await hr.api("GET", "/api/sessions/" + encodeURIComponent(sid) + "?after=" + after);
      $("watch-meta").textContent = "status " + s.status + (s.connected ? ", connected" : ", not connected") + (pattern ? "; pattern " + JSON.stringify(pattern) : "");
      for (const e of s.events) { apply(e); after = Math.max(after, e.seq); }
      hrRoom.draw($("room"), geometry, view);
      $("watch-error").textContent = "";
    } catch (err) { $("watch-error").textContent = err.message; }
  }
  document.addEventListener("DOMContentLoaded", async () => {
    $("watch-session").textContent = sid;
    try { i18n.messages = await (await fetch("/static/messages.en.json")).json(); } catch (err) { $("watch-error").textContent = err.message; }
    poll(); setInterval(poll, 500);
  });
})();
