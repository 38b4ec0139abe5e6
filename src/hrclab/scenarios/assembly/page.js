// The assembly participant page: state from the server over /ws/<token>; the person chooses the part
// they fit next (or Wait) by clicking it, by its number key (W: wait) or by Tab and Enter. Every robot
// action is shown and said in plain words (#robot-say; speech synthesis if the browser has it) when the
// round starts, and summed up ("The fast arm fitted the left bracket") when it is done. A part that is
// not free is explained on the page, not sent. An action is resent with the same client_seq after a
// reconnect until acknowledged. Everything shown is drawn from the newest state: nothing stale stays.
// Every text comes from the catalogue of the study's language (i18n.t, keys assembly.*: the scenario's
// messages.<lang>.json, docs/study.md "Languages"); every time shown is real seconds.
"use strict";
(() => {
  const t = (key, params) => i18n.t(key, params);
  const AGENTS = ["arm", "mobile"];
  let ws = null, url = null, state = null, pending = null, finished = false, retry = 500, online = false;
  let doneNow = {};  // agent -> its robot_action of the running round (between the round's end and the next state)
  let spoken = "";   // the round whose robots' plan was said aloud
  let errorKey = ""; // the board (turn, round) the shown error belongs to: a new board clears it
  let seq = Number(sessionStorage.getItem("hrclab-assembly-seq") || 0);
  const $ = (id) => document.getElementById(id);
  const lang = document.documentElement.lang || "en";
  const num = (x, digits) => new Intl.NumberFormat(lang, { maximumFractionDigits: digits, useGrouping: false }).format(x);
  // real seconds: one decimal (two significant digits under a second, as the server's lines)
  function secs(s) {
    const m = Math.floor(s / 60), rest = s - 60 * m;
    const text = m === 0 && rest > 0 && rest < 1 ? num(Number(rest.toPrecision(2)), 3) : num(Math.round(rest * 10) / 10, 1);
    return m ? t("assembly.mins_secs", { m, s: text }) : t("assembly.secs", { s: text });
  }
  const cap = (s) => s.charAt(0).toUpperCase() + s.slice(1);
  const uncap = (s) => s.charAt(0).toLowerCase() + s.slice(1);
  const words = (xs) => (xs.length < 2 ? xs.join("") : xs.slice(0, -1).join(", ") + " " + t("assembly.and") + " " + xs[xs.length - 1]);
  const partThe = (p) => t("assembly.part." + p + ".the");  // the part as the subject of a sentence
  const partAcc = (p) => t("assembly.part." + p + ".acc");  // the part as its object
  const robotName = (a) => t("assembly.robot." + a);
  const boardKey = () => (state ? state.turn + ":" + state.iteration : "");
  // a robot's line: its catalogue key (the server's say_key, say_params) in the study's language
  function line(r) {
    if (!r.say_key || !i18n.has(r.say_key)) return r.say;
    const p = Object.assign({}, r.say_params || {});
    if (p.seconds !== undefined && !Number.isNaN(Number(p.seconds))) p.seconds = num(Number(p.seconds), 3);
    return t(r.say_key, p);
  }

  // the catalogue's **bold** and [[key]] marks as elements (text nodes only: no HTML is read)
  function rich(el) {
    const out = [];
    for (const piece of String(el.dataset.text || "").split(/(\*\*[^*]+\*\*|\[\[[^\]]+\]\])/)) {
      if (!piece) continue;
      const m = /^\*\*(.+)\*\*$/.exec(piece) || /^\[\[(.+)\]\]$/.exec(piece);
      if (!m) { out.push(document.createTextNode(piece)); continue; }
      const e = document.createElement(piece.startsWith("**") ? "b" : "kbd"); e.textContent = m[1]; out.push(e);
    }
    el.replaceChildren(...out);
  }
  function youDid(action) { return action === "wait" ? t("assembly.did.you_wait") : t("assembly.did.you_fit", { part: partAcc(action) }); }
  function robotDid(agent, action, mid) {  // "The fast arm fitted the left bracket" ("the fast arm ..." mid-sentence)
    const robot = mid ? uncap(robotName(agent)) : robotName(agent);
    return action === "wait" ? t("assembly.did.robot_wait", { robot }) : t("assembly.did.robot_fit", { robot, part: partAcc(action) });
  }
  function speak(text) {
    if (!window.speechSynthesis) return;
    try { const u = new SpeechSynthesisUtterance(text); u.lang = lang; window.speechSynthesis.speak(u); } catch (e) { /* no voice */ }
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
      const name = document.createElement("span"); name.className = "name";
      name.textContent = t("assembly.part.label", { n: i + 1, part: cap(partThe(p.part)) });
      const what = document.createElement("span"); what.className = "what";
      const plan = document.createElement("span"); plan.className = "plan hidden"; plan.textContent = t("assembly.plan.fit");
      b.append(name, what, plan);
      b.addEventListener("click", () => choose(p.part));
      return b;
    }));
  }
  function busyMap() {  // part -> who fits it this round (robots' turn)
    const out = {};
    if (state.turn !== "robots") return out;
    if (state.human && state.human !== "wait") out[state.human] = t("assembly.card.you_busy");
    for (const r of state.robots || []) if (r.action !== "wait") out[r.action] = t("assembly.card.robot_busy", { robot: robotName(r.agent) });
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
      if (placed.has(p.part)) { cls = "in-place"; what = t("assembly.card.in_place"); }
      else if (busy[p.part]) { cls = "busy"; what = busy[p.part]; }
      else if (pendingPart === p.part) { cls = "busy"; what = t("assembly.card.sending"); }
      else if (missing.length) { what = t("assembly.card.needs", { parts: words(missing.map(partAcc)) }); }
      else if (state.turn === "human" && choices.has(p.part)) { cls = "free"; what = t("assembly.card.free", { key: b.dataset.key }); }
      else { cls = "open"; what = state.turn === "robots" ? t("assembly.card.nobody") : t("assembly.card.open"); }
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
  const roundSecs = (h) => secs(h.seconds !== undefined ? h.seconds : 0);  // the round's real length
  function lastRound() {
    const h = (state.history || [])[state.history.length - 1];
    if (!h) return "";
    const lines = AGENTS.map((a) => robotDid(a, h[a], false) + ".");
    lines.push(youDid(h.human) + ".");
    return t("assembly.say.round_done", { n: h.iteration, time: roundSecs(h), lines: lines.join(" ") });
  }
  function robotSay() {
    if (state.turn === "robots") {
      const says = (state.robots || []).map((r) => (doneNow[r.agent] ? t("assembly.say.done", { text: line(r) }) : line(r)));
      return t("assembly.say.round", { n: state.iteration + 1, says: says.join("\n") });
    }
    if (state.turn === "done") return lastRound() + "\n" + t("assembly.say.finished");
    if (state.iteration === 0) return t("assembly.say.first");
    return lastRound() + "\n" + t("assembly.say.next");
  }
  function turnText() {
    if (finished || state.turn === "done") return [t("assembly.turn.done"), ""];
    if (!online) return [t("assembly.turn.offline"), t("assembly.turn.offline_hint")];
    if (state.turn === "robots") {
      const n = state.iteration + 1;
      return [t("assembly.turn.robots"), state.human === "wait" ? t("assembly.turn.robots_you_wait", { n })
        : t("assembly.turn.robots_you_fit", { n, part: partAcc(state.human) })];
    }
    if (pending) return [t("assembly.turn.sending"), ""];
    const plan = state.suggested === "wait" ? t("assembly.turn.plan_wait")
      : state.suggested ? t("assembly.turn.plan_fit", { part: partAcc(state.suggested) }) : "";
    return [t("assembly.turn.human"), (plan ? plan + " " : "") + t("assembly.turn.how")];
  }
  function team() {
    const rows = [[t("assembly.you"), ""]];
    for (const a of AGENTS) rows.push([robotName(a), a]);
    return rows.map(([who, agent]) => {
      let now;
      const doing = (act) => (act === "wait" ? t("assembly.team.waiting") : t("assembly.team.fitting", { part: partAcc(act) }));
      if (state.turn === "done") now = t("assembly.team.finished");
      else if (state.turn === "human") now = agent ? t("assembly.team.robot_waits") : t("assembly.team.your_turn");
      else if (!agent) now = state.human === "wait" ? t("assembly.team.you_waiting") : t("assembly.team.you_fitting", { part: partAcc(state.human) });
      else {
        const r = (state.robots || []).find((x) => x.agent === agent);
        const act = r ? r.action : "wait";
        now = doneNow[agent] ? t("assembly.team.done", { text: doing(act) }) : doing(act);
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
    $("round").textContent = t(state.turn === "done" ? "assembly.status.rounds" : "assembly.status.round", { n: rounds });
    $("placed").textContent = t("assembly.status.placed", { n: state.in_place.length, total: state.parts.length });
    renderParts();
    const over = finished || state.turn === "done";
    $("actions").classList.toggle("hidden", over); $("legend").classList.toggle("hidden", over);
    const [head, hint] = turnText();
    const tu = $("turn"); tu.dataset.turn = finished || state.turn === "done" ? "done" : online ? state.turn : "offline";
    const h = document.createElement("span"); h.className = "hint"; h.textContent = hint;
    tu.replaceChildren(...(hint ? [head, h] : [head]));
    const title = t("assembly.title");
    document.title = state.turn === "human" && !finished ? t("assembly.title_turn", { title }) : title;
    const say = $("robot-say"); say.textContent = robotSay(); say.dataset.round = String(state.turn === "robots" ? state.iteration + 1 : state.iteration);
    $("team").replaceChildren(...team());
    $("history").replaceChildren(...(state.history || []).map((row) => {
      const li = document.createElement("li");
      const robots = AGENTS.map((a) => robotDid(a, row[a], true));
      li.textContent = t("assembly.history.row", { you: youDid(row.human), robots: robots.join("; "), time: roundSecs(row) });
      return li;
    }));
  }

  // -- choosing: refused on the page with the reason, else sent ----------------------------------------
  function choose(action) {
    if (!state) return;
    if (finished || state.turn === "done") { showError(t("assembly.error.finished")); return; }
    if (!online) { showError(t("assembly.error.offline")); return; }
    if (pending) { showError(t("assembly.error.sending")); return; }
    if (state.turn === "robots") { showError(t("assembly.error.working")); return; }
    const p = state.parts.find((x) => x.part === action);
    if (p && state.in_place.includes(action)) { showError(t("assembly.error.in_place", { part: cap(partThe(action)) })); return; }
    if (!(state.choices || []).includes(action)) {
      const missing = p ? p.needs.filter((q) => !state.in_place.includes(q)) : [];
      showError(missing.length ? t("assembly.error.not_yet", { part: partThe(action), parts: words(missing.map(partAcc)) })
        : t("assembly.error.impossible", { part: p ? cap(partThe(action)) : action }));
      return;
    }
    seq += 1; sessionStorage.setItem("hrclab-assembly-seq", String(seq));
    pending = { type: "human_action", action, client_seq: seq };
    $("error").textContent = ""; errorKey = "";
    ws.send(JSON.stringify(pending)); render();
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => { retry = 500; online = true; if (pending) ws.send(JSON.stringify(pending)); render(); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") {
        const round = m.turn === "robots" ? String(m.iteration + 1) : "";
        if (!state || state.turn !== m.turn || state.iteration !== m.iteration) doneNow = {};
        state = m; seq = Math.max(seq, m.last_client_seq || 0); gotAt = performance.now(); render(); progress();
        if (round && round !== spoken) { spoken = round; for (const r of m.robots || []) speak(line(r)); }  // said once per round
      }
      else if (m.type === "ack") { if (pending && m.client_seq === pending.client_seq) pending = null; render(); }
      else if (m.type === "robot_action") { doneNow[m.agent] = m; render(); }
      else if (m.type === "error") {  // the refusal's catalogue text (m.key); m.reason is the server's English
        showError(i18n.reason(m));
        if (pending && /possible|working|over/.test(m.reason)) pending = null;
        render();
      }
      else if (m.type === "done") {
        finished = true; render(); progress(); $("done").classList.remove("hidden");
        $("done").textContent = t("assembly.done", { real: secs(m.measured_time) });  // real seconds only
        speak(t("assembly.turn.done"));
      }
    };
    ws.onclose = (ev) => {
      online = false; render();
      if (finished || ev.code === 4403 || ev.code === 4410 || ev.code === 4001) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  // the robots' round over 5 real seconds: a bar and "About N s left.", counted down from the
  // state's robots_left (real seconds) between states
  let gotAt = 0;
  function progress() {
    const box = $("robots-progress");
    const total = state && state.turn === "robots" && !finished ? Number(state.robots_total || 0) : 0;
    if (!(total > 5) || typeof state.robots_left !== "number") { box.classList.add("hidden"); return; }
    const left = Math.max(0, state.robots_left - (performance.now() - gotAt) / 1000);
    box.classList.remove("hidden");
    box.querySelector(".fill").style.width = (100 * (1 - left / total)).toFixed(1) + "%";
    box.querySelector(".left").textContent = t("assembly.robots_left", { seconds: Math.ceil(left) });
  }
  rich($("intro")); rich($("keys"));
  document.addEventListener("hrclab:start", (ev) => { url = ev.detail.url; connect(); setInterval(progress, 200); });
  $("wait").addEventListener("click", () => choose("wait"));
  document.addEventListener("keydown", (ev) => {
    if (!state || ev.ctrlKey || ev.altKey || ev.metaKey || (ev.target && /INPUT|TEXTAREA|SELECT/.test(ev.target.tagName))) return;
    const k = ev.key.toLowerCase();
    if (k === "w") { ev.preventDefault(); choose("wait"); return; }
    const i = Number(k) - 1;
    if (Number.isInteger(i) && i >= 0 && i < state.parts.length) { ev.preventDefault(); choose(state.parts[i].part); }
  });
})();
