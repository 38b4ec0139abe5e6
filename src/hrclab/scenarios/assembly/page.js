// The assembly participant page: state from the server over /ws/<token>; the person chooses the part
// they fit next (or Wait) by clicking it, by its number key (W: wait) or by Tab and Enter. Every robot
// action is shown and said in plain words (#robot-say; speech synthesis if the browser has it) when the
// round starts, and summed up ("The fast arm fitted the left bracket") when it is done. A part that is
// not free is explained on the page, not sent. An action is resent with the same client_seq after a
// reconnect until acknowledged. Everything shown is drawn from the newest state: nothing stale stays.
"use strict";
(() => {
  const ROBOTS = { arm: "The fast arm", mobile: "The mobile manipulator" };
  let ws = null, url = null, state = null, pending = null, finished = false, retry = 500, online = false;
  let doneNow = {};  // agent -> its robot_action of the running round (between the round's end and the next state)
  let spoken = "";   // the round whose robots' plan was said aloud
  let errorKey = ""; // the board (turn, round) the shown error belongs to: a new board clears it
  let seq = Number(sessionStorage.getItem("hrclab-assembly-seq") || 0);
  const $ = (id) => document.getElementById(id);
  const secs = (s) => (Math.round(s * 10) / 10) + " s";
  const cap = (s) => s.charAt(0).toUpperCase() + s.slice(1);
  const words = (xs) => (xs.length < 2 ? xs.join("") : xs.slice(0, -1).join(", ") + " and " + xs[xs.length - 1]);
  const partName = (p) => ((state && state.parts.find((x) => x.part === p)) || { name: p }).name;
  const robotName = (a) => ROBOTS[a] || a;
  const boardKey = () => (state ? state.turn + ":" + state.iteration : "");

  function did(who, action) {  // "the fast arm fitted the left bracket" / "you waited"
    return who + (action === "wait" ? " waited" : " fitted " + partName(action));
  }
  function speak(text) {
    if (!window.speechSynthesis) return;
    try { window.speechSynthesis.speak(new SpeechSynthesisUtterance(text)); } catch (e) { /* no voice */ }
  }
  function showError(text) { $("error").textContent = text; errorKey = boardKey(); }
  function canAct() { return !!state && state.turn === "human" && !pending && !finished && online; }

  // -- the board: one button per part, made once (so keyboard focus stays where it is) ------------------
  function makeParts() {
    const board = $("board");
    if (board.children.length) return;
    board.replaceChildren(...state.parts.map((p, i) => {
      const b = document.createElement("button");
      b.type = "button"; b.className = "part"; b.dataset.part = p.part; b.dataset.key = String(i + 1);
      const name = document.createElement("span"); name.className = "name"; name.textContent = (i + 1) + " \u00b7 " + cap(p.name);
      const what = document.createElement("span"); what.className = "what";
      const plan = document.createElement("span"); plan.className = "plan hidden"; plan.textContent = "The plan expects you to fit this";
      b.append(name, what, plan);
      b.addEventListener("click", () => choose(p.part));
      return b;
    }));
  }
  function busyMap() {  // part -> who fits it this round (robots' turn)
    const out = {};
    if (state.turn !== "robots") return out;
    if (state.human && state.human !== "wait") out[state.human] = "You are fitting it";
    for (const r of state.robots || []) if (r.action !== "wait") out[r.action] = robotName(r.agent) + " is fitting it";
    return out;
  }
  function renderParts() {
    makeParts();
    const placed = new Set(state.in_place), choices = new Set(state.choices || []), busy = busyMap();
    const pendingPart = pending ? pending.action : null;
    for (const b of $("board").children) {
      const p = state.parts.find((x) => x.part === b.dataset.part);
      if (!p) continue;
      const missing = p.needs.filter((q) => !placed.has(q));
      let cls = "locked", what;
      if (placed.has(p.part)) { cls = "in-place"; what = "\u2713 In place"; }
      else if (busy[p.part]) { cls = "busy"; what = busy[p.part]; }
      else if (pendingPart === p.part) { cls = "busy"; what = "Your choice: sending\u2026"; }
      else if (missing.length) { what = "Not yet: needs " + words(missing.map(partName)) + " first"; }
      else if (state.turn === "human" && choices.has(p.part)) { cls = "free"; what = "Free: you can fit it (key " + b.dataset.key + ")"; }
      else { cls = "open"; what = state.turn === "robots" ? "Nobody fits it this round" : "Free"; }
      b.className = "part " + cls;
      b.querySelector(".what").textContent = what;
      b.querySelector(".plan").classList.toggle("hidden", !(state.turn === "human" && state.suggested === p.part));
      b.setAttribute("aria-disabled", String(!(cls === "free" && canAct())));
    }
    const w = $("wait");
    w.setAttribute("aria-disabled", String(!(canAct() && choices.has("wait"))));
    w.querySelector(".plan").classList.toggle("hidden", !(state.turn === "human" && state.suggested === "wait"));
  }

  // -- the words: the turn, the robots' speech, what each of you does, the history -------------------
  function lastRound() {
    const h = (state.history || [])[state.history.length - 1];
    if (!h) return "";
    const lines = Object.keys(ROBOTS).map((a) => cap(did(robotName(a).toLowerCase(), h[a])) + ".");
    lines.push(cap(did("you", h.human)) + ".");
    return "Round " + h.iteration + " is done (" + secs(h.time) + "): " + lines.join(" ");
  }
  function robotSay() {
    if (state.turn === "robots") {
      const says = (state.robots || []).map((r) => (doneNow[r.agent] ? "Done: " : "") + r.say);
      return "Round " + (state.iteration + 1) + ": " + says.join("\n");
    }
    if (state.turn === "done") return lastRound() + "\nThe assembly is finished.";
    if (state.iteration === 0) return "The robots are waiting for your first choice.";
    return lastRound() + "\nThe robots are waiting for your next choice.";
  }
  function turnText() {
    if (finished || state.turn === "done") return ["The assembly is finished. Thank you!", ""];
    if (!online) return ["Connection lost: reconnecting\u2026", "Your choices so far are saved."];
    if (state.turn === "robots") {
      const you = state.human === "wait" ? "you wait" : "you fit " + partName(state.human);
      return ["The robots are working: please wait", "Round " + (state.iteration + 1) + ": " + you + ". Your turn comes when the round is over."];
    }
    if (pending) return ["Your turn: sending your choice\u2026", ""];
    const plan = state.suggested === "wait" ? "to wait" : state.suggested ? "to fit " + partName(state.suggested) : "";
    return ["Your turn: choose a free part, or wait",
      (plan ? "The robots' plan expects you " + plan + "; you may choose any free part. " : "") + "Click it or press its number (W: wait)."];
  }
  function team() {
    const rows = [["You", ""]];
    for (const a of Object.keys(ROBOTS)) rows.push([robotName(a), a]);
    return rows.map(([who, agent]) => {
      let now;
      if (state.turn === "done") now = "Finished";
      else if (state.turn === "human") now = agent ? "Waits for your choice, then picks its part" : "Your turn: choose";
      else if (!agent) now = state.human === "wait" ? "Waiting this round" : "Fitting " + partName(state.human);
      else {
        const r = (state.robots || []).find((x) => x.agent === agent);
        const act = r ? r.action : "wait";
        now = (doneNow[agent] ? "Done: " : "") + (act === "wait" ? "Waiting this round" : "Fitting " + partName(act));
      }
      const li = document.createElement("li"); li.dataset.agent = agent || "human";
      const b = document.createElement("b"); b.textContent = who;
      li.append(b, now);
      return li;
    });
  }
  function render() {
    if (!state) return;
    if (errorKey && errorKey !== boardKey()) { $("error").textContent = ""; errorKey = ""; }
    const rounds = state.turn === "done" ? state.iteration : state.iteration + 1;
    $("round").textContent = state.turn === "done" ? rounds + " rounds" : "Round " + rounds;
    $("placed").textContent = state.in_place.length + " of " + state.parts.length + " parts in place";
    $("task-time").textContent = secs(state.total_time); $("work").textContent = secs(state.human_work);
    renderParts();
    const over = finished || state.turn === "done";
    $("actions").classList.toggle("hidden", over); $("legend").classList.toggle("hidden", over);
    const [head, hint] = turnText();
    const t = $("turn"); t.dataset.turn = finished || state.turn === "done" ? "done" : online ? state.turn : "offline";
    const h = document.createElement("span"); h.className = "hint"; h.textContent = hint;
    t.replaceChildren(...(hint ? [head, h] : [head]));
    document.title = (state.turn === "human" && !finished ? "Your turn \u2013 " : "") + "Assembly with two robots";
    const say = $("robot-say"); say.textContent = robotSay(); say.dataset.round = String(state.turn === "robots" ? state.iteration + 1 : state.iteration);
    $("team").replaceChildren(...team());
    $("history").replaceChildren(...(state.history || []).map((h) => {
      const li = document.createElement("li");
      const robots = Object.keys(ROBOTS).map((a) => did(robotName(a).toLowerCase(), h[a]));
      li.textContent = cap(did("you", h.human)) + "; " + robots.join("; ") + " (" + secs(h.time) + ").";
      return li;
    }));
  }

  // -- choosing: refused on the page with the reason, else sent ----------------------------------------
  function choose(action) {
    if (!state) return;
    if (finished || state.turn === "done") { showError("The assembly is finished: there is nothing left to fit."); return; }
    if (!online) { showError("Not connected: reconnecting, then choose again."); return; }
    if (pending) { showError("Your choice is being sent: one moment."); return; }
    if (state.turn === "robots") { showError("Please wait: the robots are still working on this round."); return; }
    const p = state.parts.find((x) => x.part === action);
    if (p && state.in_place.includes(action)) { showError(cap(p.name) + " is already in place."); return; }
    if (!(state.choices || []).includes(action)) {
      const missing = p ? p.needs.filter((q) => !state.in_place.includes(q)) : [];
      showError(missing.length ? "Not yet: " + p.name + " needs " + words(missing.map(partName)) + " in place first."
        : cap(p ? p.name : action) + " is not possible now.");
      return;
    }
    seq += 1; sessionStorage.setItem("hrclab-assembly-seq", String(seq));
    pending = { type: "human_action", action, client_seq: seq };
    $("error").textContent = ""; errorKey = "";
    ws.send(JSON.stringify(pending)); render();
  }
  function plainReason(reason) {
    if (/not possible now/.test(reason)) return "That choice is not possible now: choose a free part.";
    if (/working/.test(reason)) return "Please wait: the robots are still working on this round.";
    if (/over|finished/.test(reason)) return "The assembly is finished: the session is over.";
    return reason;
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => { retry = 500; online = true; if (pending) ws.send(JSON.stringify(pending)); render(); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") {
        const round = m.turn === "robots" ? String(m.iteration + 1) : "";
        if (!state || state.turn !== m.turn || state.iteration !== m.iteration) doneNow = {};
        state = m; seq = Math.max(seq, m.last_client_seq || 0); render();
        if (round && round !== spoken) { spoken = round; for (const r of m.robots || []) speak(r.say); }  // said once per round
      }
      else if (m.type === "ack") { if (pending && m.client_seq === pending.client_seq) pending = null; render(); }
      else if (m.type === "robot_action") { doneNow[m.agent] = m; render(); }
      else if (m.type === "error") { showError(plainReason(m.reason)); if (pending && /possible|working|over/.test(m.reason)) pending = null; render(); }
      else if (m.type === "done") {
        finished = true; render(); $("done").classList.remove("hidden");
        $("done").textContent = "Done, thank you! All parts are in place. The assembly took " + secs(m.total_time)
          + " of task time; you worked " + secs(m.human_work) + " of it. You may close this page.";
        speak("The assembly is finished. Thank you!");
      }
    };
    ws.onclose = (ev) => {
      online = false; render();
      if (finished || ev.code === 4403 || ev.code === 4410 || ev.code === 4001) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  document.addEventListener("hrclab:start", (ev) => { url = ev.detail.url; connect(); });
  $("wait").addEventListener("click", () => choose("wait"));
  document.addEventListener("keydown", (ev) => {
    if (!state || ev.ctrlKey || ev.altKey || ev.metaKey || (ev.target && /INPUT|TEXTAREA|SELECT/.test(ev.target.tagName))) return;
    const k = ev.key.toLowerCase();
    if (k === "w") { ev.preventDefault(); choose("wait"); return; }
    const i = Number(k) - 1;
    if (Number.isInteger(i) && i >= 0 && i < state.parts.length) { ev.preventDefault(); choose(state.parts[i].part); }
  });
})();
