// The assembly participant page: state from the server over /ws/<token>; the person clicks the part
// they fit next (or Wait); every robot action is shown and said in plain words (speech synthesis if
// the browser has it). An action is resent with the same client_seq after a reconnect until acknowledged.
"use strict";
(() => {
  let ws = null, url = null, state = null, pending = null, finished = false, retry = 500;
  let seq = Number(sessionStorage.getItem("hrclab-seq") || 0);
  const $ = (id) => document.getElementById(id);
  const secs = (s) => (Math.round(s * 10) / 10) + " s";
  function say(text) {
    const li = document.createElement("li"); li.textContent = text; $("robots").append(li);
    if (window.speechSynthesis) { try { window.speechSynthesis.speak(new SpeechSynthesisUtterance(text)); } catch (e) { /* no voice */ } }
  }
  function canAct() { return !!state && state.turn === "human" && !pending && !finished && ws && ws.readyState === 1; }
  function render() {
    if (!state) return;
    $("round").textContent = state.iteration; $("task-time").textContent = secs(state.total_time); $("work").textContent = secs(state.human_work);
    const choices = new Set(state.choices || []), placed = new Set(state.in_place);
    $("parts").replaceChildren(...state.parts.map((p, i) => {
      const b = document.createElement("button"); b.type = "button"; b.dataset.part = p.part;
      b.className = "part" + (placed.has(p.part) ? " in-place" : "") + (choices.has(p.part) ? " free" : "") + (state.suggested === p.part ? " suggested" : "");
      b.append((i + 1) + ". " + p.name);
      const small = document.createElement("small");
      small.textContent = placed.has(p.part) ? "in place" : (p.needs.length ? "needs " + p.needs.join(", ") : "needs nothing");
      b.append(small);
      b.disabled = !(canAct() && choices.has(p.part)); b.setAttribute("aria-disabled", String(b.disabled));
      b.addEventListener("click", () => send(p.part));
      return b;
    }));
    $("wait").disabled = !(canAct() && choices.has("wait"));
    const turn = { human: "Your turn: choose your next part", robots: "The robots are working\u2026", done: "The assembly is finished" }[state.turn] || state.turn;
    $("turn").textContent = turn;
    $("history").replaceChildren(...(state.history || []).map((h) => {
      const li = document.createElement("li");
      li.textContent = "you: " + h.human + ", arm: " + h.arm + ", mobile: " + h.mobile + " (" + secs(h.time) + ")";
      return li;
    }));
  }
  function send(action) {
    if (!canAct()) return;
    seq += 1; sessionStorage.setItem("hrclab-seq", String(seq));
    pending = { type: "human_action", action, client_seq: seq };
    $("error").textContent = ""; ws.send(JSON.stringify(pending)); render();
  }
  function connect() {
    ws = new WebSocket(url);
    ws.onopen = () => { retry = 500; if (pending) ws.send(JSON.stringify(pending)); render(); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "state") {
        const fresh = m.turn === "robots" && m.robots && !(state && state.turn === "robots" && state.iteration === m.iteration);
        state = m; seq = Math.max(seq, m.last_client_seq || 0); render();
        if (fresh) { $("robots").replaceChildren(); for (const r of m.robots) say(r.say); }  // announced once per round
      }
      else if (m.type === "ack") { if (pending && m.client_seq === pending.client_seq) pending = null; render(); }
      else if (m.type === "robot_action") { const li = document.createElement("li"); li.textContent = "Done: " + m.say; $("robots").append(li); }
      else if (m.type === "error") { $("error").textContent = m.reason; if (pending && /possible|working|over/.test(m.reason)) pending = null; render(); }
      else if (m.type === "done") {
        finished = true; render(); $("done").classList.remove("hidden");
        $("done").textContent = "Done, thank you! The assembly took " + secs(m.total_time) + " of task time; you worked " + secs(m.human_work) + ".";
      }
    };
    ws.onclose = (ev) => {
      render();
      if (finished || ev.code === 4403 || ev.code === 4410 || ev.code === 4001) return;
      setTimeout(connect, retry); retry = Math.min(retry * 2, 8000);
    };
  }
  document.addEventListener("hrclab:start", (ev) => { url = ev.detail.url; connect(); });
  $("wait").addEventListener("click", () => send("wait"));
  document.addEventListener("keydown", (ev) => {
    if (!state || (ev.target && /INPUT|TEXTAREA/.test(ev.target.tagName))) return;
    const k = ev.key.toLowerCase();
    if (k === "w") { ev.preventDefault(); send("wait"); return; }
    const i = Number(k) - 1;
    if (i >= 0 && i < state.parts.length && (state.choices || []).includes(state.parts[i].part)) { ev.preventDefault(); send(state.parts[i].part); }
  });
})();
