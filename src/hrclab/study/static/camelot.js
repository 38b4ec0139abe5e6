// The Camelot participant page: state from the server over /ws/<token>, actions by buttons or keys.
// An action is resent with the same client_seq after a reconnect until it is acknowledged.
// A study with puzzles (state.mode === "puzzles") is drawn by camelot_board.js (window.hrcPuzzle),
// which sends through send_msg; without puzzles this is the abstract three-button panel.
"use strict";
(() => {
  let ws = null, url = null, state = null, seq = Number(sessionStorage.getItem("hrclab-seq") || 0);
  let pending = null;  // the unacknowledged {type, action, client_seq}
  let elapsedBase = 0, elapsedAt = 0, finished = false, retry = 500;
  let turnLeft = null, turnLeftAt = 0;  // the seconds left of the turn limit when the state came
  let robotLeft = null, robotTotal = 0, robotAt = 0;  // the robot's reaction: real seconds left / in all
  const $ = (id) => document.getElementById(id);
  const t = (key, params) => i18n.t(key, params);  // the study's language (participant.js)
  const act = (a) => (i18n.has("camelot.panel.action." + a) ? t("camelot.panel.action." + a) : a);
  const buttons = ["act-good", "act-wait", "act-bad"].map($);
  let mode = null;  // "panel" or "puzzles", from the first state
  function setMode(m) {
    if (mode) return;
    mode = m.mode === "puzzles" ? "puzzles" : "panel";
    $("connecting").classList.add("hidden");
    $(mode === "puzzles" ? "puzzles" : "panel").classList.remove("hidden");
    if (mode === "puzzles") window.hrcPuzzle.init(send_msg);
  }
  // a puzzle message ({type: "begin" | "place" | "skip", ...}); false if it cannot go now
  function send_msg(msg) {
    if (pending || finished || !ws || ws.readyState !== 1) return false;
    seq += 1; sessionStorage.setItem("hrclab-seq", String(seq));
    pending = { ...msg, client_seq: seq };
    $("error").textContent = "";
    ws.send(JSON.stringify(pending));
    return true;
  }

  function setButtons() {
    const can = !!state && state.turn === "human" && !pending && !finished && ws && ws.readyState === 1;
    for (const b of buttons) b.disabled = !can;
  }
  function render() {
    if (!state) return;
    if (mode === "puzzles") { window.hrcPuzzle.render(state, { pending: !!pending, connected: !!ws && ws.readyState === 1 }); return; }
    $("placed-text").textContent = t("camelot.panel.placed", { placed: state.placed, cubes: state.cubes });
    $("wrong-note").textContent = state.wrong ? t("camelot.panel.wrong") : "";
    const board = $("board");
    const cells = [];
    for (let i = 0; i < state.cubes; i++) cells.push(hrCube(i < state.placed ? "cube placed" : "cube"));
    if (state.wrong) cells.push(hrCube("cube wrong"));
    board.replaceChildren(...cells);
    const turn = { human: t("camelot.turn.human"), robot: t("camelot.turn.robot"), done: t("camelot.turn.done") }[state.turn] || state.turn;
    $("turn").textContent = turn; $("turn").dataset.turn = state.turn;
    turnLeft = state.turn === "human" && typeof state.turn_left === "number" ? state.turn_left : null;
    turnLeftAt = performance.now();
    if (state.turn === "robot" && state.robot) $("robot-say").textContent = say(state.robot);
    $("history").replaceChildren(...(state.history || []).map((h) => {
      const li = document.createElement("li");
      li.textContent = t("camelot.panel.you", { action: (h.timed_out ? t("camelot.panel.time_up") : "") + act(h.human) }) + (h.robot ? t("camelot.panel.robot", { action: act(h.robot) }) : "");
      return li;
    }));
    elapsedBase = state.elapsed; elapsedAt = performance.now();
    setButtons();
  }
  function say(m) { return m.say_key && i18n.has(m.say_key) ? t(m.say_key, m.say_params) : m.say; }
  function hrCube(cls) { const d = document.createElement("div"); d.className = cls; return d; }
  // a robot reaction over 5 real seconds shows a bar and "About N s left." (both modes), counted
  // down between states from the state's robot.left; a reconnect mid-reaction resumes it
  function robotClock(m) {
    const r = m.turn === "robot" && m.robot && typeof m.robot.left === "number" ? m.robot : null;
    robotLeft = r ? r.left : null; robotTotal = r ? r.scaled : 0; robotAt = performance.now();
  }
  function progress() {
    const show = robotLeft !== null && robotTotal > 5 && !finished;
    const left = show ? Math.max(0, robotLeft - (performance.now() - robotAt) / 1000) : 0;
    for (const box of document.querySelectorAll(".robot-progress")) {
      box.classList.toggle("hidden", !show);
      if (!show) continue;
      box.querySelector(".fill").style.width = (100 * (1 - left / robotTotal)).toFixed(1) + "%";
      box.querySelector(".left").textContent = t("camelot.robot.left", { seconds: Math.ceil(left) });
    }
  }
  function tick() {
    progress();
    if (mode === "puzzles") { window.hrcPuzzle.tick(); return; }
    if (state && !finished) $("elapsed").textContent = (elapsedBase + (performance.now() - elapsedAt) / 1000).toFixed(1) + " s";
    if (turnLeft !== null && !pending && !finished) {
      const left = Math.max(0, turnLeft - (performance.now() - turnLeftAt) / 1000);
      $("turn").textContent = t("camelot.turn.human_left", { seconds: Math.ceil(left) });
    }
  }
  function send(action) {
    if (!state || state.turn !== "human" || pending || finished) return;
    seq += 1; sessionStorage.setItem("hrclab-seq", String(seq));
    pending = { type: "human_action", action, client_seq: seq };
    $("error").textContent = "";
    ws.send(JSON.stringify(pending));
    setButtons();
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => { retry = 500; if (pending) ws.send(JSON.stringify(pending)); setButtons(); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") { setMode(m); state = m; seq = Math.max(seq, m.last_client_seq || 0); robotClock(m); render(); }
      else if (m.type === "ack") { if (pending && m.client_seq === pending.client_seq) pending = null; setButtons(); if (mode === "puzzles") render(); }
      else if (m.type === "robot_action") { robotLeft = null; progress(); if (mode !== "puzzles") $("robot-say").textContent = say(m); }
      else if (m.type === "error") {
        if (mode === "puzzles") { pending = null; window.hrcPuzzle.error(m); render(); return; }
        $("error").textContent = i18n.reason(m); if (pending && /turn|over/.test(m.reason)) pending = null; setButtons();
      }
      else if (m.type === "done" && mode === "puzzles") { finished = true; progress(); window.hrcPuzzle.done(m); }
      else if (m.type === "done") {
        finished = true; setButtons();
        if (state && state.history && state.history.length && !state.history[state.history.length - 1].robot) $("robot-say").textContent = t("camelot.say.solved");
        $("done").classList.remove("hidden");
        $("done").textContent = t("camelot.panel.done", { real: hr_secs(m.measured_time) });  // real seconds only
        $("elapsed").textContent = (m.measured_time || 0).toFixed(1) + " s";
      }
    };
    ws.onclose = (ev) => {
      setButtons();
      if (finished || ev.code === 4403 || ev.code === 4410 || ev.code === 4001) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  function hr_secs(s) { const m = Math.floor(s / 60), rest = (s - 60 * m).toFixed(1); return m ? t("camelot.mins_secs", { m, s: rest }) : t("camelot.secs", { s: rest }); }

  document.addEventListener("hrclab:start", (ev) => { url = ev.detail.url; connect(); setInterval(tick, 100); });
  for (const b of buttons) b.addEventListener("click", () => send(b.dataset.action));
  document.addEventListener("keydown", (ev) => {
    if (mode !== "panel") return;  // the puzzle page has its own keys (camelot_board.js)
    if (ev.target && /INPUT|TEXTAREA/.test(ev.target.tagName)) return;
    const a = { 1: "good", g: "good", 2: "wait", w: "wait", 3: "bad", b: "bad" }[ev.key.toLowerCase()];
    if (a) { ev.preventDefault(); send(a); }
  });
})();
